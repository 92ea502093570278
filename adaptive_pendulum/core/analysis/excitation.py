"""Persistent excitation (50): the windowed excitation matrix of a law's regressor, its smallest eigenvalue and
least-excited direction, live (one block at a time, as the feedforward node runs it) and offline.

    R(t) = integral over [t - rho, t] of W^T W dt        (50): alpha I_r <= R <= beta I_r

W is the law's regressor: Craig's W (42) of the measured signals, W_d (42) of the desired ones for (44), W_d (38)
for the 8-weight laws (45)/(46). W_d (38) is block-diagonal, so R is too: each neuron's 4 x 4 block is analysed
on its own (Section VI: "each neuron can be treated separately"). The window is evaluated once per publish
period 1/rate: rows of W are collected per block of B = 1/(rate dt) samples, each block's Gram matrix is formed
once, and R is the sum of the last m = rho rate blocks (rho rounded to a whole number of blocks), so the live
cost per sample is one row written. The offline path feeds the same blocks through the same kernel, so the
node's rows equal the offline ones.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..model.signals import DDTH_D, DTH, DTH_D, TH, TH_D
from ..params.table import BY_NAME
from .windows import time_key

DEFAULT_RHO = BY_NAME["excitation.rho"].default  # the parameter table is their one home
DEFAULT_RATE = BY_NAME["excitation.rate"].default
#: Below this relative smallest eigenvalue (lambda_min / lambda_max of a block) a direction is not excited.
NOT_EXCITED = 1e-8


COMPACT_DESIRED, COMPACT_MEASURED, NETWORK = 0, 1, 2  # W_d (42) for (44), W (42) for Craig, W_d (38)


def kind_of(law) -> int:
    return NETWORK if len(law.labels) == 8 else COMPACT_MEASURED if law.needs_acceleration else COMPACT_DESIRED


@njit(cache=True)
def regressor_row(kind, l2, d, x, acc, out):
    """One sample's regressor W (2 x r) into out: (42) of the desired signals (44) or of the measured ones with
    the measured acceleration (Craig), or (38), row i = x_i in neuron i's four columns (doc/paper-notes.md#4)."""
    out[:, :] = 0.0
    if kind == NETWORK:
        x1 = d[DTH_D] - d[DTH_D + 1]
        for i in range(2):
            out[i, 4 * i] = d[DDTH_D + i]
            out[i, 4 * i + 1] = x1
            out[i, 4 * i + 2] = d[TH_D]
            out[i, 4 * i + 3] = d[TH_D + 1]
        return
    if kind == COMPACT_MEASURED:
        q0, q1, dq0, dq1, ddq0, ddq1 = x[TH], x[TH + 1], x[DTH], x[DTH + 1], acc[0], acc[1]
    else:
        q0, q1, dq0, dq1 = d[TH_D], d[TH_D + 1], d[DTH_D], d[DTH_D + 1]
        ddq0, ddq1 = d[DDTH_D], d[DDTH_D + 1]
    out[0, 0] = ddq0
    out[1, 1] = ddq1
    out[0, 2] = l2 * (dq0 - dq1)
    out[1, 2] = -out[0, 2]
    out[0, 3] = l2 * (q0 - q1)
    out[1, 3] = -out[0, 3]


@njit(cache=True)
def _rows(kind, l2, des, state, acc, out):
    for k in range(des.shape[0]):
        regressor_row(kind, l2, des[k], state[k], acc[k], out[k])


def regressors(law, desired: np.ndarray, state: np.ndarray, acceleration: np.ndarray | None = None) -> np.ndarray:
    """The law's regressor W (2 x r) at every sample, (N, 2, r)."""
    d = np.ascontiguousarray(desired, dtype=float)
    n = d.shape[0]
    acc = np.zeros((n, 2)) if acceleration is None else np.ascontiguousarray(acceleration, dtype=float)
    out = np.zeros((n, 2, len(law.labels)))
    _rows(kind_of(law), law.pendulum.length ** 2, d, np.ascontiguousarray(state, dtype=float), acc, out)
    return out


@njit(cache=True)
def gram(rows, dt, out):
    """out = dt * sum_k W_k^T W_k over the rows (n, 2, r) of one block, in a fixed order."""
    n, m, r = rows.shape
    out[:, :] = 0.0
    for k in range(n):
        for a in range(m):
            for i in range(r):
                v = rows[k, a, i]
                if v != 0.0:
                    for j in range(r):
                        out[i, j] += v * rows[k, a, j]
    for i in range(r):
        for j in range(r):
            out[i, j] *= dt


def blocks_of(labels) -> list[slice]:
    """The independent blocks of R: one neuron each for the 8-weight laws (38), the whole matrix otherwise."""
    return [slice(0, 4), slice(4, 8)] if len(labels) == 8 else [slice(0, len(labels))]


def least_excited(r: np.ndarray, labels) -> tuple[list[float], np.ndarray]:
    """Per block: its smallest eigenvalue, and its unit eigenvector (largest component positive) placed in the
    block's entries of an r-vector."""
    lams, vec = [], np.zeros(len(labels))
    for b in blocks_of(labels):
        w, v = np.linalg.eigh(r[b, b])
        u = v[:, 0]
        if u[np.argmax(np.abs(u))] < 0:
            u = -u
        lams.append(float(w[0]))
        vec[b] = u
    return lams, vec


def value_labels(labels) -> tuple[str, ...]:
    """The published row after t: the smallest eigenvalue (per neuron for the 8-weight laws), then the
    least-excited direction in the law's parameter names."""
    heads = ("min_eigenvalue_1", "min_eigenvalue_2") if len(labels) == 8 else ("min_eigenvalue",)
    return heads + tuple(labels)


@dataclass(frozen=True)
class Window:
    """rho and the publish period as whole numbers of samples: B per block, m blocks per window."""

    dt: float
    rate: float = DEFAULT_RATE
    rho: float = DEFAULT_RHO

    @property
    def block(self) -> int:
        return max(1, int(round(1.0 / (self.rate * self.dt)))) if self.rate > 0 else 0

    @property
    def blocks(self) -> int:
        return max(1, int(round(self.rho / (self.block * self.dt))))

    @property
    def rho_s(self) -> float:
        """rho as used: a whole number of publish periods."""
        return round(self.blocks * self.block * self.dt, 9)


class Monitor:
    """The windowed excitation of one law, fed one sample's regressor at a time (the node) or one block at a time
    (offline); `push` returns the row [lambda_min..., direction...] at each block end, else None."""

    def __init__(self, law, window: Window):
        self.law = law
        self.window = window
        self.labels = tuple(law.labels)
        r = len(self.labels)
        self.rows = np.zeros((window.block, 2, r))
        self.kind, self.l2 = kind_of(law), law.pendulum.length ** 2
        self.fill = 0
        self.grams: deque[np.ndarray] = deque(maxlen=window.blocks)
        self._g = np.zeros((r, r))

    def push(self, d: np.ndarray, x: np.ndarray, acc: np.ndarray) -> np.ndarray | None:
        """One sample's desired signals, state and (Craig) measured acceleration."""
        regressor_row(self.kind, self.l2, d, x, acc, self.rows[self.fill])
        self.fill += 1
        if self.fill < self.window.block:
            return None
        self.fill = 0
        return self._close(self.rows)

    def push_block(self, rows: np.ndarray) -> np.ndarray:
        """A whole block of B samples' regressors (B, 2, r) at once (offline)."""
        return self._close(np.ascontiguousarray(rows))

    def _close(self, rows) -> np.ndarray:
        gram(rows, self.window.dt, self._g)
        self.grams.append(self._g.copy())
        r = np.zeros_like(self._g)
        for g in self.grams:
            r += g
        self.window_matrix = r
        lams, vec = least_excited(r, self.labels)
        return np.concatenate([lams, vec])


@dataclass
class Series:
    """The offline excitation of a run: t of each block end, the rows the node publishes there, each block's own
    Gram matrix and the window matrix R at each block end."""

    t: np.ndarray
    rows: np.ndarray
    labels: tuple[str, ...]
    blocks: np.ndarray
    matrices: np.ndarray
    window: Window


def series(law, t: np.ndarray, desired, state, acceleration=None, window: Window | None = None) -> Series:
    """What the feedforward node publishes on feedforward/excitation, for the samples of a run."""
    window = window or Window(float(t[1] - t[0]) if t.size > 1 else 1e-4)
    w = regressors(law, desired, state, acceleration)
    mon = Monitor(law, window)
    b = window.block
    r = len(law.labels)
    nb = w.shape[0] // b
    rows = np.zeros((nb, len(value_labels(law.labels))))
    blocks, mats = np.zeros((nb, r, r)), np.zeros((nb, r, r))
    for i in range(nb):
        rows[i] = mon.push_block(w[i * b:(i + 1) * b])
        blocks[i] = mon.grams[-1]
        mats[i] = mon.window_matrix
    ends = np.arange(nb, dtype=int) * b + b - 1
    return Series(t=np.asarray(t)[ends] if nb else np.zeros(0), rows=rows, labels=value_labels(law.labels),
                  blocks=blocks, matrices=mats, window=window)


def _entry(s: Series, law, a: float, b: float) -> dict | None:
    """alpha of (50) on [a, b]: the smallest eigenvalue of R over the windows of rho that lie inside [a, b] (over
    [a, b] itself if it is shorter than rho), and the least-excited direction where it is attained."""
    dt, block = s.window.dt, s.window.block
    if s.t.size == 0 or b > s.t[-1] + block * dt + 1e-9:
        return None
    inside = np.flatnonzero((s.t >= a + s.window.rho_s - dt - 1e-9) & (s.t <= b + 1e-9))
    if inside.size:
        lam = np.min(s.rows[inside, :len(blocks_of(law.labels))], axis=1)
        mat = s.matrices[int(inside[np.argmin(lam)])]
    else:  # shorter than rho: the blocks that lie in [a, b]
        sel = np.flatnonzero((s.t - (block - 1) * dt >= a - 1e-9) & (s.t <= b + 1e-9))
        if not sel.size:
            return None
        mat = s.blocks[sel].sum(axis=0)
    lams, vec = least_excited(mat, law.labels)
    return {"min_eigenvalue": float(min(lams)),
            "least_excited": {name: round(float(v), 6) + 0.0 for name, v in zip(law.labels, vec)}}


def summary(law, t, desired, state, acceleration, windows, window: Window) -> dict:
    """metrics.json "excitation": {"rho_s", "windows": {WINDOW: {"min_eigenvalue", "least_excited"}}}; windows
    are (a, b) pairs, keyed like tracking_rms."""
    s = series(law, t, desired, state, acceleration, window)
    return {"rho_s": window.rho_s,
            "windows": {f"{time_key(a)}-{time_key(b)}": _entry(s, law, a, b) for a, b in windows}}


def relative_eigen(r: np.ndarray, labels) -> list[tuple[float, np.ndarray]]:
    """Per block of R: its smallest eigenvalue relative to its largest, and that direction (an r-vector, largest
    component positive)."""
    out = []
    for b in blocks_of(labels):
        w, v = np.linalg.eigh(r[b, b])
        u = np.zeros(len(labels))
        u[b] = v[:, 0] if v[np.argmax(np.abs(v[:, 0])), 0] >= 0 else -v[:, 0]
        out.append((float(w[0] / w[-1]) if w[-1] > 0 else 0.0, u))
    return out


# --- a scenario's trajectory before it runs (`adaptive-pendulum excitation`) -----------------------------------------

RANK_TOLERANCE = 1e-9  # an eigenvalue below this times the block's largest counts as zero
STEP_S = 1e-3  # the integral's step (the desired signals are smooth at this scale)


def trajectory_gram(experiment, t0: float = 0.0, t1: float | None = None) -> np.ndarray:
    """(50)'s integral of W_d^T W_d over [t0, t1] (r x r) for the experiment's trajectory and law, at zero tracking
    error (Craig's W of the measured signals is then W_d), by the trapezoid rule at STEP_S."""
    dt = experiment.dt
    t1 = experiment.duration if t1 is None else t1
    stride = max(1, int(round(STEP_S / dt)))
    k0, k1 = int(round(t0 / dt)), int(round(t1 / dt))
    des = experiment.schedule.samples(k0, k1 - k0 + 1, dt)[::stride]
    w = regressors(experiment.law, des, des[:, :4], des[:, DDTH_D:DDTH_D + 2])
    weights = np.full(len(des), stride * dt)
    weights[[0, -1]] *= 0.5
    return np.einsum("k,kij,kil->jl", weights, w, w)


def excitation(experiment, t0: float = 0.0, t1: float | None = None) -> list[dict]:
    """Per independent block (the compact vector, or each neuron): (50)'s eigenvalues over [t0, t1], the rank, and
    alpha = the smallest; zero (to rounding) means a direction of the parameter error is never excited."""
    g = trajectory_gram(experiment, t0, t1)
    labels = experiment.law.labels
    out = []
    for i, sl in enumerate(blocks_of(labels)):
        eig = np.linalg.eigvalsh(g[sl, sl])
        eig = np.where(eig > RANK_TOLERANCE * max(eig.max(), 0.0), eig, 0.0)  # rounding noise is zero
        name = "compact" if len(labels) == 4 else f"neuron {i + 1}"
        out.append({"parameters": name, "labels": list(labels[sl]), "eigenvalues": eig.tolist(),
                    "rank": int(np.count_nonzero(eig)), "of": eig.size, "alpha": float(eig.min())})
    return out
