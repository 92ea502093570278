"""The law ids the kernels dispatch on (a numba kernel cannot take a Python class)."""

CRAIG, GAS_COMPACT, GAS_NEURAL, DELTA = 0, 1, 2, 3
