"""The packed per-law context array that the numba kernels read: one layout shared by every law."""

from __future__ import annotations

import numpy as np

KP, KD, PSI = 0, 2, 4  # two entries each: Kp, Kd (8)/(34), Psi (6)
LENGTH, MGL = 6, 7  # known L and m g L (29)
MINV = 8  # two entries: the 1/I_i in (44)/(45) (true inertia, or 1 when lumped into Gamma: doc/paper-notes.md#9)
INERTIA_MIN = 10  # Craig's lower bound on I-hat (doc/paper-notes.md#11)
GAINS = 11  # up to eight adaptation gains (Gamma diagonal, or eta per input)
# the robust modification (robust.py, kernels/robust.py): its id, gains, and per estimate est0 and the box
ROBUST, SIGMA_GAIN, NU, DEAD_ZONE_WIDTH = 19, 20, 21, 22
PRIOR, LOWER, UPPER = 23, 31, 39  # eight entries each, in the law's layout
SIZE = UPPER + 8


def pack(kp, kd, psi, length, mgl, minv, inertia_min, gains, robust=None) -> np.ndarray:
    """The context vector c for one law instance; `robust` = (modification id, sigma, nu, dead-zone width, est0,
    lower, upper) in the law's layout, None for the paper's law."""
    c = np.zeros(SIZE)
    c[KP:KP + 2] = kp
    c[KD:KD + 2] = kd
    c[PSI:PSI + 2] = psi
    c[LENGTH] = length
    c[MGL] = mgl
    c[MINV:MINV + 2] = minv
    c[INERTIA_MIN] = inertia_min
    g = np.asarray(gains, dtype=float)
    c[GAINS:GAINS + g.size] = g
    if robust is not None:
        mod, sigma, nu, width, prior, lower, upper = robust
        c[ROBUST], c[SIGMA_GAIN], c[NU], c[DEAD_ZONE_WIDTH] = mod, sigma, nu, width
        for at, v in ((PRIOR, prior), (LOWER, lower), (UPPER, upper)):
            v = np.asarray(v, dtype=float)
            c[at:at + v.size] = v
    return c
