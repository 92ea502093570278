# Fig. 7: neural controller, delta rule (46), eta = 0.1 per sample; Table II gains, dt = 0.1 ms.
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
    learning_law: delta
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    delta:
      eta: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
