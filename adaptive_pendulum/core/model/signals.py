"""The layouts of the two arrays every kernel reads, as named indices (numba folds them in as constants).

d  one desired sample  [th1d, th2d, dth1d, dth2d, ddth1d, ddth2d]: joint i's angle is d[TH_D + i], and so on;
x  the measured state  [th1, th2, dth1, dth2]: joint i's angle is x[TH + i], its velocity x[DTH + i].
"""

TH_D, DTH_D, DDTH_D = 0, 2, 4  # d: desired angles, velocities, accelerations of joints 0 and 1
TH, DTH = 0, 2  # x: measured angles, velocities of joints 0 and 1
DESIRED_SIZE, STATE_SIZE = 6, 4
