# config/robust_real_plant.yaml (doc/robustness.md, scenario 1): Craig's law (41) on (47)/(48) with what a real
# plant adds: sensor noise of 1e-3 rad and 1e-3 rad/s (seeded), the acceleration as the low-passed difference of the
# measured velocity (50 Hz), torque limits of 80 and 100 N m, Coulomb friction of 0.5 N m at each pivot; and the
# projection of the estimates onto a box of +-50 % around the nominal 1, against the windup under saturation.
/**:
  ros__parameters:
    dt: 0.0001
    duration: 12.0
    trajectory:
      types: [paper_pe]
      starts: [0.0]
    learning_law: craig
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    noise:
      angle_std: 0.001
      velocity_std: 0.001
      seed: 1
      acceleration: filtered
      acceleration_cutoff: 50.0
    saturation:
      torque: [80.0, 100.0]
    friction:
      coulomb: [0.5, 0.5]
    robust:
      modification: projection
      lower: [0.5, 0.5, 0.5, 0.5]
      upper: [2.0, 2.0, 2.0, 2.0]
