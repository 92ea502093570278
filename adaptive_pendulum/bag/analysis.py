"""A bag's run as arrays and its metrics.json dict (core/metrics.py `compute`), from the bag alone.

The time grid is rebuilt as t_k = k dt from the stamps (k = stamp / dt_ns) and the recorded `dt`, so a bag
of an offline run gives exactly simulate's numbers. The law, the pendulum, the period, the schedule and the
learning stop come from the nodes' parameters recorded on /parameter_events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import topics as T
from ..core import metrics
from ..core.experiment import pendulum_from, sample_count
from ..core.parameters import FF, PLANT, TRAJ
from . import BagError, cdr
from .params import node_key
from .reader import Bag, Topic

NEEDED = (T.JOINT_STATES, T.DESIRED, T.ESTIMATES)


@dataclass
class RunData:
    """What metrics and figures need, on the full grid t_k = k dt (NaN where the bag has no sample)."""

    path: str
    scenario: str
    law: str
    dt: float
    duration: float
    t: np.ndarray
    desired: np.ndarray
    state: np.ndarray
    estimates: np.ndarray
    labels: tuple[str, ...]
    parameters: dict[str, dict]
    pendulum: object
    learning_stop_time: float
    starts: tuple[float, ...]
    diverged_at: float | None
    samples_recorded: int
    changes: list = field(default_factory=list)  # (log time ns, node, {name: value}) of sets during the run
    notes: list[str] = field(default_factory=list)


def _groups(topic: Topic):
    """Indices of the messages of each size (decoders need one layout)."""
    for size in np.unique(topic.sizes):
        idx = np.flatnonzero(topic.sizes == size)
        ends = np.cumsum(topic.sizes)
        starts = ends - topic.sizes
        blob = b"".join(topic.blob[a:a + size] for a in starts[idx].tolist()) if idx.size < topic.count else topic.blob
        yield idx, np.full(idx.size, size), blob


def _rows(topic: Topic) -> tuple[np.ndarray, list[str]]:
    """All rows of a Float64MultiArray topic whose last dimension is labelled with the row's element names."""
    rows, labels = [], None
    for _, sizes, blob in _groups(topic):
        d = cdr.decode_multi_arrays(sizes, blob, topic.name)
        if not d.labels:
            raise BagError(f"{topic.name}: Float64MultiArray without a layout (expected labelled dimensions)")
        names = d.labels[-1].split(",")
        if labels is not None and names != labels:
            raise BagError(f"{topic.name}: the element labels change within the bag ({labels} then {names})")
        labels = names
        if d.arrays["data"].shape[1] % len(names):
            raise BagError(f"{topic.name}: {d.arrays['data'].shape[1]} elements are not rows of {len(names)}")
        rows.append(d.arrays["data"].reshape(-1, len(names)))
    return np.vstack(rows), labels


def _index(t_or_ns: np.ndarray, dt: float, name: str, *, ns: bool) -> np.ndarray:
    period = T.dt_ns(dt)
    ticks = t_or_ns / period if ns else t_or_ns / dt
    k = np.rint(ticks).astype(np.int64)
    if np.any(np.abs(ticks - k) > 1e-3) or np.any(k < 0):
        raise BagError(f"{name}: sample times are not on the grid k dt (dt = {dt:g} s)")
    return k


def _need(values: dict | None, node: str, keys: tuple[str, ...], path) -> dict:
    if values is None:
        raise BagError(f"{path}: no parameters of {node} in the bag (/parameter_events), cannot tell the run's setup")
    missing = [k for k in keys if k not in values]
    if missing:
        raise BagError(f"{path}: {node}'s parameters in the bag lack {', '.join(missing)}")
    return values


def load(path, *, salvage: bool = False, quiet: bool = False) -> RunData:
    bag = Bag(path, list(NEEDED), salvage=salvage, quiet=quiet)
    params = bag.parameters()
    plant = _need(params.get(node_key(params, PLANT) or ""), PLANT, ("dt", "duration", "pendulum.length", "pendulum.mass",
                                                                     "pendulum.inertia", "pendulum.gravity"), bag.path)
    ff = _need(params.get(node_key(params, FF) or ""), FF, ("learning_law",), bag.path)
    traj = params.get(node_key(params, TRAJ) or "") or plant
    dt, duration = float(plant["dt"]), float(plant["duration"])
    n = sample_count(duration, dt)
    names = {s: bag.find(s) for s in NEEDED}
    for s, name in names.items():
        if name is None:
            raise BagError(f"{bag.path}: the bag has no {s} topic (needed: {', '.join(NEEDED)})")
    js = bag.topic(names[T.JOINT_STATES], cdr.JOINT_STATE)
    parts = [cdr.decode_joint_states(sizes, blob, js.name) for _, sizes, blob in _groups(js)]
    stamps = np.concatenate([p.stamp_ns for p in parts])
    pos = np.vstack([p.arrays["position"] for p in parts])
    vel = np.vstack([p.arrays["velocity"] for p in parts])
    if pos.shape[1] != 2 or vel.shape[1] != 2:
        raise BagError(f"{js.name}: expected position and velocity of 2 joints, got {pos.shape[1]} and {vel.shape[1]}")
    k = _index(stamps, dt, js.name, ns=True)
    if np.unique(k).size != k.size:
        raise BagError(f"{js.name}: {k.size - np.unique(k).size} samples appear twice")
    if k.max() >= n:
        raise BagError(f"{js.name}: samples beyond the recorded duration {duration:g} s")
    t = np.arange(n) * dt
    state = np.full((n, 4), np.nan)
    state[k, 0:2], state[k, 2:4] = pos, vel
    des_rows, des_labels = _rows(bag.topic(names[T.DESIRED], cdr.MULTI_ARRAY))
    if des_labels != list(T.DESIRED_LABELS):
        raise BagError(f"{names[T.DESIRED]}: element labels {des_labels}, expected {list(T.DESIRED_LABELS)}")
    desired = np.full((n, 6), np.nan)
    kd = _index(des_rows[:, 0], dt, names[T.DESIRED], ns=False)
    inside = kd < n
    desired[kd[inside]] = des_rows[inside, 1:]
    est_rows, est_labels = _rows(bag.topic(names[T.ESTIMATES], cdr.MULTI_ARRAY))
    if not est_labels or est_labels[0] != "t":
        raise BagError(f"{names[T.ESTIMATES]}: the first element must be t, labels are {est_labels}")
    labels = tuple(est_labels[1:])
    estimates = np.full((n, len(labels)), np.nan)
    ke = _index(est_rows[:, 0], dt, names[T.ESTIMATES], ns=False)
    estimates[ke[ke < n]] = est_rows[ke < n, 1:]
    notes = []
    last = int(k.max())
    have = np.zeros(n, bool)
    have[k] = True
    gaps = np.flatnonzero(~have[:last + 1])
    if gaps.size:
        raise BagError(f"{js.name}: {gaps.size} samples missing (first at t = {t[gaps[0]]:.6g} s): messages were lost")
    for name, arr in ((names[T.DESIRED], desired), (names[T.ESTIMATES], estimates)):
        miss = np.flatnonzero(np.isnan(arr[:last + 1]).any(axis=1))
        if miss.size:
            if not bag.contents.complete:
                last = min(last, int(miss[0]) - 1)
            else:
                raise BagError(f"{name}: {miss.size} samples missing (first at t = {t[miss[0]]:.6g} s): messages were lost")
    if not bag.contents.complete:
        notes.append(f"salvaged a truncated bag: samples up to t = {t[max(last, 0)]:.6g} s")
        state[last + 1:] = np.nan
        estimates[last + 1:] = np.nan
    diverged = None if last >= n - 1 else float(t[min(last + 1, n - 1)])
    return RunData(path=str(bag.path), scenario=bag.scenario or "unknown", law=str(ff["learning_law"]), dt=dt,
                   duration=duration, t=t, desired=desired, state=state, estimates=estimates, labels=labels,
                   parameters=params, pendulum=pendulum_from(plant),
                   learning_stop_time=float(ff.get("learning_stop_time", -1.0)),
                   starts=tuple(float(s) for s in traj.get("trajectory.starts", [0.0])), diverged_at=diverged,
                   samples_recorded=last + 1, changes=bag.parameter_changes(), notes=notes)


def setup_lines(r: RunData) -> list[str]:
    """How the run was made, from its recorded parameters: law and gains, period, pendulum, trajectory, changes."""
    p = r.parameters
    ff = p.get(node_key(p, FF) or "", {})
    plant = p.get(node_key(p, PLANT) or "", {})
    traj = p.get(node_key(p, TRAJ) or "", plant)
    law = ff.get("learning_law", r.law)
    gains = {k: v for k, v in ff.items() if k.startswith(law + ".")}
    lines = [f"law {law}: " + ", ".join(f"{k} = {v}" for k, v in gains.items())
             + f"; kp = {ff.get('kp')}, kd = {ff.get('kd')}, psi = {ff.get('psi')}, initial {ff.get('initial_estimates')}"
             + (f", learning stops at {ff.get('learning_stop_time'):g} s" if ff.get("learning_stop_time", -1) >= 0 else ""),
             f"dt {plant.get('dt')} s, duration {plant.get('duration')} s, integrator {plant.get('integrator')}",
             "pendulum: " + ", ".join(f"{k.split('.', 1)[1]} = {v}" for k, v in plant.items() if k.startswith("pendulum.")),
             f"trajectory {traj.get('trajectory.types')} from {traj.get('trajectory.starts')} s"]
    for log, node, changed in r.changes:
        lines.append(f"at t = {log * 1e-9:.4f} s {node} set " + ", ".join(f"{k} = {v}" for k, v in changed.items()))
    return lines


def metrics_of(r: RunData) -> dict:
    return metrics.compute(scenario=r.scenario, law=r.law, dt=r.dt, duration=r.duration, labels=r.labels, t=r.t,
                           desired=r.desired, state=r.state, estimates=r.estimates, pendulum=r.pendulum,
                           learning_stop_time=r.learning_stop_time, starts=r.starts, diverged_at=r.diverged_at)


def metrics_from_bag(path, *, salvage: bool = False, quiet: bool = True) -> dict:
    """metrics.json of the run recorded in the bag at `path` (same schema as simulate's)."""
    return metrics_of(load(path, salvage=salvage, quiet=quiet))
