# config/example_two_sines.yaml (doc/scenarios.md, example 2): two frequencies per joint,
# th1d = 1.4 sin 3t - 0.6 sin 7t, th2d = cos 2t - 0.5 cos 5t, with the GAS law (45) on the 8 weights. Persistently
# exciting: each neuron's four inputs are independent functions of time, so (50) has full rank and the weights
# converge to their true values.
/**:
  ros__parameters:
    dt: 0.0001
    duration: 20.0
    trajectory:
      types: [sines]
      starts: [0.0]
      segment1:
        offsets: [0.0, 0.0]
        joint1:
          amplitudes: [1.4, -0.6]
          frequencies: [3.0, 7.0]
          phases: [0.0, 0.0]
        joint2:
          amplitudes: [1.0, -0.5]
          frequencies: [2.0, 5.0]
          phases: [1.5707963267948966, 1.5707963267948966]
    kp: [25.0, 25.0]
    kd: [10.0, 10.0]
    psi: [1.0, 1.0]
    learning_law: gas_neural
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    gas_neural:
      gamma: [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]
