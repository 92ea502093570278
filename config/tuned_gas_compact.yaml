# tuned by `adaptive-pendulum tune --scenario paper_gas_compact --generations 40 --population 16 --seed 0` (gas_compact, gas_compact.gamma); before/after:
# before: slowest 2 % settle 2.750 s, slowest/fastest t90 1.83: target met
# after: slowest 2 % settle 1.354 s, slowest/fastest t90 1.59: target met
# (target: every parameter within 2 % by 4.0 s and staying, slowest t90 <= 2.0x the fastest; 104 gain sets simulated)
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
      gamma: [2.695063625425754, 1.019652228655584, 4.646127831127296, 15.546758399845494]
