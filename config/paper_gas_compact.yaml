# Fig. 6(a): neural controller, GAS law with the compact parameter vector (44); Table II gains, dt = 0.1 ms.
/**:
  ros__parameters:
    dt: 0.0001
    duration: 12.0
    trajectory:
      types: [paper_pe]
      starts: [0.0]
    kp: [25.0, 25.0]
    kd: [10.0, 10.0]
    psi: [1.0, 1.0]
    learning_law: gas_compact
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    gas_compact:
      gamma: [2.0, 2.0, 4.0, 20.0]
