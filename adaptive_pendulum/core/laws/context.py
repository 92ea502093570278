"""The packed per-law context array that the numba kernels read: one layout shared by every law."""

from __future__ import annotations

import numpy as np

KP, KD, PSI = 0, 2, 4  # two entries each: Kp, Kd (8)/(34), Psi (6)
LENGTH, MGL = 6, 7  # known L and m g L (29)
MINV = 8  # two entries: the 1/I_i in (44)/(45) (true inertia, or 1 when lumped into Gamma: doc/paper-notes.md#9)
INERTIA_MIN = 10  # Craig's lower bound on I-hat (doc/paper-notes.md#11)
GAINS = 11  # up to eight adaptation gains (Gamma diagonal, or eta per input)
SIZE = GAINS + 8


def pack(kp, kd, psi, length, mgl, minv, inertia_min, gains) -> np.ndarray:
    """The context vector c for one law instance."""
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
    return c
