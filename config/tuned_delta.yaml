# tuned by `adaptive-pendulum tune --scenario paper_delta --generations 40 --population 16 --seed 0` (delta, delta.eta); before/after:
# before: slowest 2 % settle never, slowest/fastest t90 inf: target NOT met
# after: slowest 2 % settle 11.317 s, slowest/fastest t90 1.50: target NOT met
# (target: every parameter within 2 % by 4.0 s and staying, slowest t90 <= 2.0x the fastest; 682 gain sets simulated)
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
      eta: [0.27604524161671695, 0.1075320539801781, 0.2905922529070008, 0.5694814260819653,
        0.10142479016077391, 0.00846339637198717, 0.41698095181252137, 0.09339337286566995]
