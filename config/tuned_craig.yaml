# tuned by `adaptive-pendulum tune --scenario paper_craig --generations 40 --population 16 --seed 0` (craig, craig.gamma); before/after:
# before: slowest 2 % settle 2.791 s, slowest/fastest t90 3.24: target NOT met
# after: slowest 2 % settle 1.145 s, slowest/fastest t90 1.73: target met
# (target: every parameter within 2 % by 4.0 s and staying, slowest t90 <= 2.0x the fastest; 240 gain sets simulated)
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
      gamma: [2.453326175251026, 0.8223726398322833, 4.942028631631283, 8.79971852311043]
      inertia_min: 0.05
