"""Parameter sweeps: many gain sets and/or initial estimates of one experiment, batched through run_batch.

Runs go through `Experiment.run_batch` in chunks (numba spreads a chunk's runs over the cores); each chunk's
full-rate logs (N x (r + 6) doubles per run, about 13 MB for 12 s at 0.1 ms with 8 weights) are reduced to
metrics and dropped before the next chunk, so memory stays bounded by `memory_mb` whatever the number of runs.
"""

from __future__ import annotations

import copy
from typing import Sequence

import numpy as np

from . import metrics
from .errors import BadInput
from .experiment import Experiment

DEFAULT_MEMORY_MB = 256.0


def batch_inputs(experiment: Experiment, gains=None, initial_estimates=None) -> tuple[np.ndarray, np.ndarray]:
    """(estimates (B, r), contexts (B, nc)) for run_batch: one row per run.

    gains: the law's adaptation gains per run (Gamma diagonal or eta, as `<law>.<gain_name>`);
    initial_estimates: Pi-hat = [I1, I2, b, k] per run (mapped through (37) for the 8-weight laws).
    Give either or both (then of equal length); what is omitted is the experiment's own.
    """
    if gains is None and initial_estimates is None:
        raise BadInput("sweep needs gains or initial_estimates (a list with one entry per run)")
    n = len(gains) if gains is not None else len(initial_estimates)
    if gains is not None and initial_estimates is not None and len(initial_estimates) != n:
        raise BadInput(f"sweep got {len(gains)} gain sets but {len(initial_estimates)} initial estimates")
    if n == 0:
        raise BadInput("sweep got no runs")
    law = copy.deepcopy(experiment.law)
    own_gains = law.gains.copy()
    own_estimates = experiment.law.estimates.copy()
    est = np.empty((n, own_estimates.size))
    ctx = np.empty((n, law.context().size))
    for i in range(n):
        law.configure(gains=own_gains if gains is None else gains[i])
        if initial_estimates is None:
            law.estimates[:] = own_estimates
        else:
            law.set_compact(initial_estimates[i])
        est[i] = law.estimates
        ctx[i] = law.context()
    return est, ctx


def chunk_size(experiment: Experiment, memory_mb: float = DEFAULT_MEMORY_MB) -> int:
    """Runs per run_batch call so that the chunk's logs fit in memory_mb (at least one run)."""
    per_run = experiment.n_samples * (experiment.law.estimates.size + 10) * 8  # est, x, u, u_PD, acc
    return max(1, int(memory_mb * 2**20 // per_run))


def sweep(experiment: Experiment, gains: Sequence | None = None, initial_estimates: Sequence | None = None,
          memory_mb: float = DEFAULT_MEMORY_MB) -> list[dict]:
    """One metrics dict (metrics.of_run) per run, in order; each also holds the run's `sweep` inputs."""
    est, ctx = batch_inputs(experiment, gains, initial_estimates)
    chunk = chunk_size(experiment, memory_mb)
    out = []
    for a in range(0, est.shape[0], chunk):
        for i, run in enumerate(experiment.run_batch(est[a:a + chunk], ctx[a:a + chunk]), start=a):
            m = metrics.of_run(run, None if gains is None else gains[i])  # the gains this run had
            m["sweep"] = {"gains": None if gains is None else [float(v) for v in gains[i]],
                          "initial_estimates": (None if initial_estimates is None
                                                else [float(v) for v in initial_estimates[i]])}
            out.append(m)
    return out
