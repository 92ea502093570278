# Fig. 5: Craig's model-based adaptive computed-torque controller (2) with adaptation law (41); Table II gains, dt = 0.1 ms.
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
    learning_law: craig
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    craig:
      gamma: [1.0, 1.0, 2.0, 15.0]
      inertia_min: 0.05
