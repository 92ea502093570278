# Fig. 6(b): neural controller, GAS law on the 8 weights (45); Table II gains, dt = 0.1 ms.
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
    learning_law: gas_neural
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    gas_neural:
      gamma: [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]
