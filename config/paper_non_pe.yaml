# Fig. 8: non-persistently exciting training (doc/paper-notes.md#16). Delta rule with per-input rates (Fig. 8 text):
# eta = 1e-5 for ddth_id, 5e-5 for dth1d - dth2d, 1e-3 for th1d and th2d. Train on th1d = 1 - cos 2t,
# th2d = sin 2t; freeze the weights at 5 s (PD stays on); switch to (47)/(48) at 2 pi s; run to 12 s.
/**:
  ros__parameters:
    dt: 0.0001
    duration: 12.0
    trajectory:
      types: [non_pe, paper_pe]
      starts: [0.0, 6.283185307179586]
    kp: [25.0, 25.0]
    kd: [10.0, 10.0]
    psi: [1.0, 1.0]
    learning_law: delta
    learning_stop_time: 5.0
    initial_estimates: [1.0, 1.0, 0.8, 0.8]
    delta:
      eta: [1.0e-5, 5.0e-5, 1.0e-3, 1.0e-3, 1.0e-5, 5.0e-5, 1.0e-3, 1.0e-3]
