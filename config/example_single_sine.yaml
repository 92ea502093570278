# config/example_single_sine.yaml (doc/scenarios.md, example 1): one sinusoid on both joints,
# th1d = 1.2 cos 3t, th2d = 0.6 cos 3t, with the GAS law (45) on the 8 weights. Not persistently exciting: each
# neuron's four inputs [ddth_id, dth1d - dth2d, th1d, th2d] are combinations of cos 3t and sin 3t only, so (50)
# has rank 2 of 4 and the weights settle on wrong values.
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
          amplitudes: [1.2]
          frequencies: [3.0]
          phases: [1.5707963267948966]
        joint2:
          amplitudes: [0.6]
          frequencies: [3.0]
          phases: [1.5707963267948966]
    kp: [25.0, 25.0]
    kd: [10.0, 10.0]
    psi: [1.0, 1.0]
    learning_law: gas_neural
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    gas_neural:
      gamma: [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]
