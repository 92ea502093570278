# tuned by `adaptive-pendulum tune --scenario paper_gas_neural --generations 80 --population 32 --seed 0` (gas_neural, gas_neural.gamma); before/after:
# before: slowest 2 % settle 8.138 s, slowest/fastest t90 4.04: target NOT met
# after: slowest 2 % settle 4.367 s, slowest/fastest t90 2.03: target NOT met
# (target: every parameter within 2 % by 4.0 s and staying, slowest t90 <= 2.0x the fastest; 2246 gain sets simulated)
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
      gamma: [6.103791763972069, 5.321721291583776, 476.6544530066555, 165.2976299276048,
        3.485867200495537, 4.861642156336526, 39.15633122855618, 143.31595159998975]
