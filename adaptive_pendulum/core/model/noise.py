"""Seeded sensor noise that is a function of the sample index: the noise of sample k is the same whoever draws it.

A counter-based generator: channel j of sample k (j = 0, 1 the angles, 2, 3 the velocities) is SplitMix64's output
for the counter 4 k + j under a key made from the seed (Steele, Lea & Flood, "Fast splittable pseudorandom number
generators", OOPSLA 2014: SplitMix64 is a counter-based generator, output = mix(key + (i + 1) gamma), and passes
BigCrush). Two such uniforms give two Gaussians by Box-Muller (channels 0/1 and 2/3). So the offline loop, the plant
node in lockstep or in real time, and a run restarted at sample k all draw the same numbers: there is no stream
state to carry or to keep in step. numpy's generators cannot do this cheaply (their Gaussians consume a variable
number of raw draws, so sample k's value depends on the draws before it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
CHANNELS = 4  # th1, th2, dth1, dth2
_TWO53 = 1.0 / 9007199254740992.0  # 2^-53


@njit(cache=True)
def mix(z):
    """SplitMix64's finaliser (a bijection of the 64-bit integers)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def key_of(seed: int) -> np.uint64:
    """The generator's key for `noise.seed` (mixed, so that seeds 0, 1, 2 give unrelated streams)."""
    return np.uint64(mix(np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF)))


@njit(cache=True)
def uniform(key, i):
    """Counter i's uniform in (0, 1] (53 bits)."""
    z = mix(np.uint64(key) + (np.uint64(i) + np.uint64(1)) * GAMMA)
    return (float(z >> _S11) + 1.0) * _TWO53


@njit(cache=True)
def gaussians(key, k, out):
    """The four standard Gaussians of sample k (Box-Muller on counters 4k .. 4k + 3)."""
    base = np.uint64(k) * np.uint64(CHANNELS)
    for pair in range(2):
        u1 = uniform(key, base + np.uint64(2 * pair))
        u2 = uniform(key, base + np.uint64(2 * pair + 1))
        r = math.sqrt(-2.0 * math.log(u1))
        out[2 * pair] = r * math.cos(2.0 * math.pi * u2)
        out[2 * pair + 1] = r * math.sin(2.0 * math.pi * u2)


@njit(cache=True)
def measure(key, k, x, angle_std, velocity_std, out):
    """out = x + noise of sample k: angle_std on th1, th2 (rad), velocity_std on dth1, dth2 (rad/s)."""
    n = np.empty(CHANNELS)
    gaussians(key, k, n)
    out[0] = x[0] + angle_std * n[0]
    out[1] = x[1] + angle_std * n[1]
    out[2] = x[2] + velocity_std * n[2]
    out[3] = x[3] + velocity_std * n[3]


def draws(seed: int, k0: int, n: int) -> np.ndarray:
    """(n, 4) standard Gaussians of samples k0 .. k0 + n - 1 (for tests and figures)."""
    key = key_of(seed)
    out = np.empty((n, CHANNELS))
    for i in range(n):
        gaussians(key, k0 + i, out[i])
    return out
