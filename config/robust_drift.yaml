# config/robust_drift.yaml (doc/robustness.md, scenario 2): Craig's law (41) for 120 s on doc/scenarios.md's
# example 1 (one sinusoid, joints in phase: the compact regressor (42) has rank 3 of 4, k is not excited), with
# sensor noise of 1e-2 rad and 1e-2 rad/s. The pure law lets k drift; the sigma-modification holds it.
/**:
  ros__parameters:
    dt: 0.0001
    duration: 120.0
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
    learning_law: craig
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    noise:
      angle_std: 0.01
      velocity_std: 0.01
      seed: 0
    robust:
      modification: sigma
      sigma: 0.05
