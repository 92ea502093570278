"""Parameter sweeps: many gain sets and/or initial estimates of one experiment, batched through run_batch; and
grids of any scenario parameters (`adaptive-pendulum sweep`), whose points that share an experiment are batched.

Runs go through `Experiment.run_batch` in chunks (numba spreads a chunk's runs over the cores); each chunk's
full-rate logs (N x (r + 6) doubles per run, about 13 MB for 12 s at 0.1 ms with 8 weights) are reduced to
metrics and dropped before the next chunk, so memory stays bounded by `memory_mb` whatever the number of runs.
"""

from __future__ import annotations

import copy
import itertools
import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import yaml

from ..analysis import metrics
from ..errors import BadInput
from .experiment import Experiment
from ..laws import law_class
from ..laws.robust import PARAMETERS as ROBUST_PARAMETERS
from ..laws.robust import Robust
from ..params.scenario import SCENARIO_PARAMETERS
from ..params.table import BY_NAME
from ...graph import FEEDFORWARD_CONTROLLER

DEFAULT_MEMORY_MB = 256.0


def batch_inputs(experiment: Experiment, gains=None, initial_estimates=None,
                 robust: Sequence[Robust] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(estimates (B, r), contexts (B, nc)) for run_batch: one row per run.

    gains: the law's adaptation gains per run (Gamma diagonal or eta, as `<law>.<gain_name>`);
    initial_estimates: Pi-hat = [I1, I2, b, k] per run (mapped through (37) for the 8-weight laws);
    robust: the robust modification per run (core/laws/robust.py).
    Give any of them (then of equal length); what is omitted is the experiment's own.
    """
    if gains is None and initial_estimates is None and robust is None:
        raise BadInput("sweep needs gains or initial_estimates (a list with one entry per run)")
    n = len(next(v for v in (gains, initial_estimates, robust) if v is not None))
    if gains is not None and initial_estimates is not None and len(initial_estimates) != n:
        raise BadInput(f"sweep got {len(gains)} gain sets but {len(initial_estimates)} initial estimates")
    if robust is not None and len(robust) != n:
        raise BadInput(f"sweep got {n} runs but {len(robust)} robust modifications")
    if n == 0:
        raise BadInput("sweep got no runs")
    law = copy.deepcopy(experiment.law)
    own_gains = law.gains.copy()
    own_estimates = experiment.law.estimates.copy()
    est = np.empty((n, own_estimates.size))
    ctx = np.empty((n, law.context().size))
    own_robust = law.robust
    for i in range(n):
        law.configure(gains=own_gains if gains is None else gains[i],
                      robust=own_robust if robust is None else robust[i])
        if initial_estimates is None:
            law.estimates[:] = own_estimates
        else:
            law.set_compact(initial_estimates[i])
        est[i] = law.estimates
        ctx[i] = law.context()
    return est, ctx


def chunk_size(experiment: Experiment, memory_mb: float = DEFAULT_MEMORY_MB) -> int:
    """Runs per run_batch call so that the chunk's logs fit in memory_mb (at least one run)."""
    extra = 6 if experiment.conditions.active else 0  # the true state and the applied torque
    per_run = experiment.n_samples * (experiment.law.estimates.size + 10 + extra) * 8  # est, x, u, u_PD, acc
    return max(1, int(memory_mb * 2**20 // per_run))


def sweep(experiment: Experiment, gains: Sequence | None = None, initial_estimates: Sequence | None = None,
          memory_mb: float = DEFAULT_MEMORY_MB, robust: Sequence[Robust] | None = None) -> list[dict]:
    """One metrics dict (metrics.of_run) per run, in order; each also holds the run's `sweep` inputs."""
    est, ctx = batch_inputs(experiment, gains, initial_estimates, robust)
    chunk = chunk_size(experiment, memory_mb)
    out = []
    for a in range(0, est.shape[0], chunk):
        for i, run in enumerate(experiment.run_batch(est[a:a + chunk], ctx[a:a + chunk]), start=a):
            m = metrics.of_run(run, None if gains is None else gains[i],  # the gains this run had
                               None if robust is None else robust[i])
            m["sweep"] = {"gains": None if gains is None else [float(v) for v in gains[i]],
                          "initial_estimates": (None if initial_estimates is None
                                                else [float(v) for v in initial_estimates[i]])}
            out.append(m)
    return out


# --- grids of scenario parameters (`adaptive-pendulum sweep`) ------------------------------------------------

@dataclass(frozen=True)
class Axis:
    """One grid axis: a scenario parameter (or one element of an array parameter, `name[i]`) and its values."""

    name: str
    index: int | None
    values: tuple

    @property
    def label(self) -> str:
        return self.name if self.index is None else f"{self.name}[{self.index}]"


def _split(text: str) -> list[str]:
    """V1,V2,... split on the commas outside brackets ([1, 2],[3, 4] is two values)."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def parse_axis(text: str) -> Axis:
    """`NAME=V1,V2,...` or `NAME[i]=V1,...` (values typed by YAML), checked against the parameter table."""

    name, sep, raw = text.partition("=")
    name = name.strip()
    m = re.fullmatch(r"([A-Za-z_][\w.]*)(?:\[(\d+)\])?", name)
    if not sep or not m or not raw.strip():
        raise BadInput(f"--grid {text!r}: expected NAME=V1,V2,... (e.g. --grid 'gas_neural.gamma[7]=25,50,100')")
    base, index = m.group(1), None if m.group(2) is None else int(m.group(2))
    spec = SCENARIO_PARAMETERS.get(base)
    if spec is None:
        raise BadInput(f"--grid {base}: unknown parameter (see `adaptive-pendulum parameters`)")
    is_list = isinstance(spec.default, list)
    if index is not None and not is_list:
        raise BadInput(f"--grid {name}: {base} is not an array, it has no element [{index}]")
    if index is not None and spec.length is not None and index >= spec.length:
        raise BadInput(f"--grid {name}: {base} has {spec.length} elements (indices 0-{spec.length - 1})")
    values = []
    for v in _split(raw):
        try:
            value = yaml.safe_load(v) if v else None
        except yaml.YAMLError:
            raise BadInput(f"--grid {name}: value {v!r} is not valid YAML") from None
        if value is None:
            raise BadInput(f"--grid {name}: an empty value in {raw!r}")
        if isinstance(value, str):  # YAML 1.1 reads 1e5 as a string
            try:
                value = float(value)
            except ValueError:
                pass
        values.append(value)
    if len(set(map(repr, values))) != len(values):
        raise BadInput(f"--grid {name}: a value appears twice in {raw!r}")
    return Axis(base, index, tuple(values))


def grid_points(scenario, axes: Sequence[Axis]) -> list[dict]:
    """The cartesian product: per point the overrides on top of the scenario's (an element sets its array from
    the scenario's value), each checked like a -p."""

    labels = [a.label for a in axes]
    if len(set(labels)) != len(labels):
        raise BadInput(f"--grid: an axis appears twice ({', '.join(labels)})")
    if len({a.name for a in axes if a.index is None} & {a.name for a in axes if a.index is not None}):
        raise BadInput("--grid: a whole array and one of its elements cannot both be axes")
    out = []
    for combo in itertools.product(*(a.values for a in axes)):
        over = dict(scenario.overrides)
        for a, v in zip(axes, combo):
            spec = BY_NAME[a.name]
            if a.index is None:
                over[a.name] = spec.coerce(v)
            else:
                arr = list(over.get(a.name, _value_of(scenario, a.name)))
                if a.index >= len(arr):
                    raise BadInput(f"--grid {a.label}: {a.name} has {len(arr)} elements here")
                arr[a.index] = spec.coerce([v])[0]
                over[a.name] = arr
        for key, value in over.items():
            reason = BY_NAME[key].check(BY_NAME[key].coerce(value))
            if reason:
                point = ", ".join(f"{a.label}={v}" for a, v in zip(axes, combo))
                raise BadInput(f"sweep point {point}: {reason}")
        out.append({"grid": dict(zip(labels, combo)), "overrides": over})
    return out


def _value_of(scenario, name: str):

    return scenario.node_values(BY_NAME[name].nodes[0])[name]


def _with(scenario, overrides: dict):
    """The scenario with these overrides (in place of its own)."""
    return type(scenario)(scenario.name, scenario.path, scenario.sections, dict(overrides))


def scenario_of(scenario, point: dict):
    """One grid point's scenario (grid_points): to run it elsewhere, e.g. through the node graph."""
    return _with(scenario, point["overrides"])


def _batch_key(scenario, over: dict) -> tuple:
    """Points that differ only in the law's gains, initial estimates and robust modification share one experiment
    (one batch)."""

    cls = law_class(_with(scenario, over).node_values(FEEDFORWARD_CONTROLLER)["learning_law"])
    gain = f"{cls.name}.{cls.gain_name}"
    return tuple(sorted((k, repr(v)) for k, v in over.items()
                        if k not in (gain, "initial_estimates") + ROBUST_PARAMETERS))


def evaluate(scenario, points: Sequence[dict], memory_mb: float = DEFAULT_MEMORY_MB, progress=None,
             monitors: bool = True) -> list[dict]:
    """metrics.of_run of every point, in order; points sharing an experiment run batched (sweep()). monitors
    False: without metrics.json's excitation and lyapunov (the monitors' summaries cost more than a short run)."""
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault(_batch_key(scenario, p["overrides"]), []).append(i)
    out: list[dict | None] = [None] * len(points)
    done = 0
    for idx in groups.values():

        ex = Experiment.from_scenario(_with(scenario, points[idx[0]]["overrides"]))
        if not monitors:
            ex.excitation_window = None
        values = [_with(scenario, points[i]["overrides"]).node_values(FEEDFORWARD_CONTROLLER) for i in idx]
        res = sweep(ex, gains=[v[ex.law.gain_parameter] for v in values],
                    initial_estimates=[v["initial_estimates"] for v in values], memory_mb=memory_mb,
                    robust=[Robust.of(v) for v in values])
        for i, m in zip(idx, res):
            m.pop("sweep", None)
            out[i] = m
        done += len(idx)
        if progress:
            progress(done, len(points))
    return out


SKIP = ("scenario", "law", "dt", "duration", "stopped_early", "segments", "sweep", "events", "diverged_at_s")


def flatten(m: dict) -> dict:
    """Every metric of a metrics.json dict as one flat row: `I1.settle_2pct_s`, `w11.rel_error.4.0`,
    `tracking_rms.10.0-12.0.norm`, `excitation.windows.0.0-5.0.min_eigenvalue`, `lyapunov.increases`, ...,
    and diverged_at_s last."""
    row: dict = {}

    def put(prefix: str, v) -> None:
        if isinstance(v, dict):
            for k, x in v.items():
                put(f"{prefix}.{k}" if prefix else str(k), x)
        else:
            row[prefix] = v

    for key, value in m.items():
        if key in SKIP:
            continue
        if key in ("parameters", "weights"):
            put("", value)
        elif value is None and key in ("excitation", "lyapunov"):
            row[key] = None
        else:
            put(key, value)
    row["diverged_at_s"] = m.get("diverged_at_s")
    return row


def columns(rows: Sequence[dict]) -> list[str]:
    """The CSV header of flattened rows: every key in first-seen order, diverged_at_s last; a key that is a group
    of other columns in another row (a window a diverged run did not reach, null there) is left out: its
    sub-columns stay empty in that row."""
    names = list(dict.fromkeys(k for r in rows for k in r if k != "diverged_at_s"))
    prefixes = {".".join(k.split(".")[:i]) for k in names for i in range(1, k.count(".") + 1)}
    keep = [k for k in names if not (k in prefixes and all(r.get(k) is None for r in rows))]
    return keep + ["diverged_at_s"]
