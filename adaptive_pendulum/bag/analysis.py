"""A bag's run as arrays and its metrics.json dict (core/metrics.py `compute`), from the bag alone.

The time grid is t_k = k dt from the stamps and the recorded `dt`, so a bag of an offline run gives exactly
simulate's numbers. The setup (pendulum, period, schedule) comes from the nodes' recorded parameters; what ran
when (the segments: law, learning, gains) and how the run ended from the nodes' reports on diagnostics.

Honest about the end: a bag that ends early is analysed up to its last complete sample (every per-sample topic
present) and says where and why it ends; it is DIVERGED only where the plant reported the divergence.
Samples missing in the middle are lost messages: an error, never filled in.
"""

from __future__ import annotations

import json

from dataclasses import dataclass, field

import numpy as np

from ..core import memory
from ..core.params import build as config
from ..core.analysis import metrics, monitors
from ..core.sim.feedforward import learning_mask
from ..graph import FEEDFORWARD_CONTROLLER, PENDULUM_PLANT, TRAJECTORY_GENERATOR
from ..core.model.pendulum import COMPACT_LABELS
from ..core.errors import BadInput
from ..core.model.trajectory import EQUATIONS, Sines
from ..wire import codecs, status
from ..wire import topics as T
from . import BagError
from .params import node_key
from .reader import Bag, Topic

NEEDED = (T.JOINT_STATES, T.DESIRED, T.ESTIMATES)
PER_SAMPLE = (T.JOINT_STATES, T.PD_EFFORT, T.FF_EFFORT, T.ESTIMATES, T.ACCELERATION)
READ = PER_SAMPLE + (T.DESIRED, T.DIAGNOSTICS, T.EXCITATION, T.LYAPUNOV)


@dataclass
class RunData:
    """What metrics and figures need, on t_k = k dt for the samples the bag holds completely (k = 0 .. end)."""

    path: str
    scenario: str
    law: str  # the law that ran, or "a -> b" for a run that switched
    dt: float
    duration: float  # as planned
    t: np.ndarray
    desired: np.ndarray
    state: np.ndarray
    estimates: np.ndarray  # in `labels`: the run's own layout, or Pi-hat (37) when the layout changed
    labels: tuple[str, ...]
    parameters: dict[str, dict]
    pendulum: object
    learning_stop_time: float
    starts: tuple[float, ...]
    diverged_at: float | None
    samples_recorded: int
    segments: list[dict] = field(default_factory=list)  # compute()'s segment dicts
    stopped_early: dict | None = None
    events: dict = field(default_factory=dict)
    timing: dict | None = None  # the plant's timing summary (nodes/timing.py); None for an offline run
    changes: list = field(default_factory=list)  # (log time ns, node, {name: value}) of sets during the run
    notes: list[str] = field(default_factory=list)
    trajectory: list[dict] | None = None  # config.trajectory_of the generator's recorded parameters
    discontinuities: list[str] = field(default_factory=list)  # the generator's warnings about its joins
    acceleration: np.ndarray | None = None  # joint_accelerations (Craig's W (42), the excitation monitor)
    model: object = None  # the law that ran (a LearningLaw; None after a law switch): the monitors'
    excitation_window: object = None
    monitored: dict = field(default_factory=dict)  # recorded monitor rows: topic -> (k, values, labels) or None

    @property
    def switches(self) -> list[tuple[float, str]]:
        """(time, 'a -> b') of each change of law."""
        return [(round(s["start_k"] * self.dt, 9), f"{p['law']} -> {s['law']}")
                for p, s in zip(self.segments, self.segments[1:]) if p["law"] != s["law"]]

    @property
    def marks(self) -> list[tuple[float, str]]:
        """(time, what) of every segment boundary: a law switch, learning off or on, a gain change."""
        out = []
        for p, s in zip(self.segments, self.segments[1:]):
            what = (f"{p['law']} -> {s['law']}" if p["law"] != s["law"] else
                    f"learning {'on' if s['learning_enabled'] else 'off'}"
                    if p["learning_enabled"] != s["learning_enabled"] else "gains")
            out.append((round(s["start_k"] * self.dt, 9), what))
        return out


def _need(values: dict | None, node: str, keys: tuple[str, ...], path) -> dict:
    if values is None:
        raise BagError(f"{path}: no parameters of {node} in the bag (/parameter_events), cannot tell the run's setup")
    missing = [k for k in keys if k not in values]
    if missing:
        raise BagError(f"{path}: {node}'s parameters in the bag lack {', '.join(missing)}")
    return values


def _by_size(topic: Topic):
    """(indices, sizes, blob) of the messages of each size (a decoder needs one layout)."""
    ends = np.cumsum(topic.sizes)
    starts = ends - topic.sizes
    for size in np.unique(topic.sizes):
        idx = np.flatnonzero(topic.sizes == size)
        blob = topic.blob if idx.size == topic.count else b"".join(topic.blob[a:a + size] for a in starts[idx].tolist())
        yield idx, np.full(idx.size, size), blob


def _contiguous(k: np.ndarray, name: str, planned: int, dt: float) -> int:
    """The last sample of a per-sample topic whose samples run 0 .. last without a gap (-1 if none); nothing is
    allocated for the samples a topic lacks (a stray sample far out costs no memory)."""
    if k.size == 0:
        return -1
    uniq = np.unique(k)
    if uniq.size != k.size:
        raise BagError(f"{name}: {k.size - uniq.size} samples appear twice")
    last = int(uniq[-1])
    if last >= planned or uniq[0] < 0:
        raise BagError(f"{name}: samples beyond the recorded duration {(planned - 1) * dt:g} s")
    if last + 1 != uniq.size:  # sorted and unique: the first k that is not its own index follows a gap
        first = int(np.flatnonzero(uniq != np.arange(uniq.size))[0])
        raise BagError(f"{name}: {last + 1 - uniq.size} samples missing (first at t = {first * dt:.6g} s): "
                       "messages were lost")
    return last


def _put(out: np.ndarray, k: np.ndarray, values: np.ndarray) -> None:
    """out[k] = values for the samples k the arrays hold (a topic may run ahead of joint_states)."""
    inside = k < out.shape[0]
    out[k[inside]] = values[inside]


def load(path, *, salvage: bool = False, progress=None, remap: dict[str, str] | None = None) -> RunData:
    """A run from its bag; remap: contract topic -> recorded name, for a bag whose topics were remapped (on top of
    the remaps the recorder stored)."""
    bag = Bag(path, list(READ), salvage=salvage, progress=progress, remap=remap)
    params = bag.initial_parameters() or bag.parameters()
    plant = _need(params.get(node_key(params, PENDULUM_PLANT) or ""), PENDULUM_PLANT,
                  ("dt", "duration", "pendulum.length", "pendulum.mass", "pendulum.inertia", "pendulum.gravity"),
                  bag.path)
    ff = _need(params.get(node_key(params, FEEDFORWARD_CONTROLLER) or ""), FEEDFORWARD_CONTROLLER, ("learning_law",),
               bag.path)
    traj = params.get(node_key(params, TRAJECTORY_GENERATOR) or "") or plant
    dt, duration = float(plant["dt"]), float(plant["duration"])
    planned = config.sample_count(duration, dt)
    names = {s: bag.find(s) for s in READ}
    for s in NEEDED:
        if names[s] is None:
            raise BagError(f"{bag.path}: the bag has no {s} topic (needed: {', '.join(NEEDED)}; a remapped topic: "
                           f"--topic {s}:=RECORDED_NAME; recorded: {', '.join(sorted(bag.types))})")
    js_codec = codecs.JointStates(dt)
    js = bag.topic(names[T.JOINT_STATES], T.JOINT_STATE_TYPE)
    ks, xs = zip(*(js_codec.decode_many(sizes, blob, js.name) for _, sizes, blob in _by_size(js)))
    k_js, x_js = np.concatenate(ks), np.vstack(xs)
    ends = {js.name: _contiguous(k_js, js.name, planned, dt)}
    # memory follows the samples the bag holds (up to joint_states' last), never the planned duration
    n = ends[js.name] + 1
    memory.check_plan(n, dt, n * dt, memory.ANALYSIS_BYTES_PER_SAMPLE, f"the analysis of {bag.path}", BagError)
    t = np.arange(n) * dt
    state = np.full((n, 4), np.nan)
    state[k_js] = x_js
    desired = np.full((n, 6), np.nan)
    des_codec = codecs.Desired(dt)
    for _, data in bag.topic(names[T.DESIRED], T.MULTI_ARRAY_TYPE).messages():
        k0, rows = des_codec.decode(data)
        m = min(rows.shape[0], max(n - k0, 0))
        desired[k0:k0 + m] = rows[:m]
    est_topic = bag.topic(names[T.ESTIMATES], T.MULTI_ARRAY_TYPE)
    groups = codecs.decode_rows(js_codec, est_topic.sizes, est_topic.blob, est_topic.name)
    k_est = np.concatenate([g.k for g in groups])
    ends[est_topic.name] = _contiguous(k_est, est_topic.name, planned, dt)
    reports = bag.reports()
    final = next((r for r in reversed(reports) if r.kind == status.RUN and r.values.get("state") in status.FINAL), None)
    intruded = set((final.values.get("intruders") or {}) if final is not None else ())  # #12: the plant dropped them
    acceleration = np.full((n, 2), np.nan)
    for s in (T.PD_EFFORT, T.FF_EFFORT, T.ACCELERATION):
        if names[s] is not None and bag.topics[names[s]].count:
            top = bag.topics[names[s]]
            k = js_codec.k_of_stamps(top.log_ns, top.name)  # log time = the sample time (stamp or row time)
            if s in intruded:  # the bag holds the other publisher's messages too, with the same stamps
                k = np.unique(k)
            ends[top.name] = _contiguous(k, top.name, planned, dt)
            if s == T.ACCELERATION:
                for g in codecs.decode_rows(js_codec, top.sizes, top.blob, top.name):
                    _put(acceleration, g.k, g.values)
    covered = np.flatnonzero(np.isnan(desired[:, 0]))
    ends[names[T.DESIRED]] = int(covered[0]) - 1 if covered.size else n - 1
    last = min(ends.values())
    if last < 0:
        raise BagError(f"{bag.path}: no complete sample (every topic of sample 0): nothing to analyse")

    diverged = (float(final.values["diverged_at_s"])
                if final is not None and final.values.get("state") == status.DIVERGED else None)
    notes, stopped = [], None
    remapped = {c: names[c] for c in READ if c in bag.remap and names[c] is not None}
    if remapped:
        notes.append("topics used: " + ", ".join(f"{c} = {n}" for c, n in remapped.items()))
    if last < planned - 1:
        short = sorted(name for name, e in ends.items() if e == last)
        who = ("every topic stops" if len(short) == len(ends)
               else f"{', '.join(short)} {'stops' if len(short) == 1 else 'stop'}")
        where = f"ends at t = {t[last]:.3f} s of {duration:.3f} s: {who}"
        notes.append(where)
        if diverged is None:
            reason = (final.values.get("reason")
                      if final is not None and final.values.get("state") != status.COMPLETE else None)
            lacks = (bag.metadata or {}).get("custom_data", {}).get("lacks") if bag.metadata else None
            stopped = {"at_s": round(float(t[last]), 9),
                       "reason": reason or where + (f" (the recorder lacks {lacks})" if lacks else "")}
    if not bag.contents.complete:
        notes.append(f"salvaged a truncated bag: samples up to t = {t[last]:.6g} s")

    segments = _segments(reports, ff, groups, last, dt)
    layouts = {tuple(s["labels"]) for s in segments}
    if len(layouts) == 1:
        labels = layouts.pop()
        estimates = np.full((n, len(labels)), np.nan)
        for g in groups:
            _put(estimates, g.k, g.values)
    else:  # the layout changed: the whole run in Pi-hat through (37), each segment in its own layout
        labels = COMPACT_LABELS
        estimates = np.full((n, 4), np.nan)
        pend = config.pendulum_from(plant)
        for g in groups:
            _put(estimates, g.k, metrics.as_compact(g.labels, g.values, pend))
        for s in segments:
            own = np.full((n, len(s["labels"])), np.nan)
            for g in groups:
                if g.labels == tuple(s["labels"]):
                    _put(own, g.k, g.values)
            s["estimates"] = own[s["start_k"]:s["end_k"] + 1]
    laws = [s["law"] for s in segments]
    law = " -> ".join(x for i, x in enumerate(laws) if i == 0 or laws[i - 1] != x)
    events = _events(final, reports, bag)
    timing = final.values.get("timing") if final is not None and final.values.get("source") != "offline" else None
    joins = next((r.values.get("discontinuities") or [] for r in reports if r.kind == status.TRAJECTORY), [])
    sl = slice(0, last + 1)
    model = None
    if len({seg["law"] for seg in segments}) == 1 and "dt" in ff:  # the monitors' law (a switch: none)
        model = config.law_from({**ff, "learning_law": segments[0]["law"]},
                                config.pendulum_from({**plant, **{k: v for k, v in ff.items()
                                                                  if k.startswith("pendulum.")}}))
    monitored = {name: _rows(bag, names.get(name), js_codec) for name in (T.EXCITATION, T.LYAPUNOV)}
    return RunData(path=str(bag.path), scenario=bag.scenario or "unknown", law=law, dt=dt, duration=duration,
                   t=t[sl], desired=desired[sl], state=state[sl], estimates=estimates[sl], labels=tuple(labels),
                   parameters=params, pendulum=config.pendulum_from(plant),
                   learning_stop_time=float(ff.get("learning_stop_time", -1.0)),
                   starts=tuple(float(s) for s in traj.get("trajectory.starts", [0.0])), diverged_at=diverged,
                   samples_recorded=last + 1, segments=segments, stopped_early=stopped, events=events, timing=timing,
                   changes=bag.parameter_changes(), notes=notes,
                   trajectory=config.trajectory_of(traj) if "trajectory.types" in traj else None,
                   discontinuities=list(joins), acceleration=acceleration[sl], model=model,
                   excitation_window=monitors.window_of(ff, dt), monitored=monitored)


def _rows(bag, name, codec):
    """A monitor topic's recorded rows (k, values, labels), or None when the bag does not have it."""
    if name is None or not bag.topics[name].count:
        return None
    top = bag.topic(name, T.MULTI_ARRAY_TYPE)
    groups = codecs.decode_rows(codec, top.sizes, top.blob, top.name)
    g = groups[-1] if len(groups) == 1 else max(groups, key=lambda g: g.k.size)
    order = np.argsort(g.k)
    return g.k[order], g.values[order], g.labels


def _segments(reports, ff: dict, groups, last: int, dt: float) -> list[dict]:
    """The segments from the feedforward's configuration reports (or, in a bag without them, from its parameters)."""
    conf = [r.values for r in reports
            if r.kind == status.CONFIGURATION and "law" in r.values and r.values["sample"] <= last]
    if not conf:
        labels = groups[0].labels
        learn = learning_mask(last + 1, dt, ff.get("learning_enabled", True), ff.get("learning_stop_time", -1.0))
        cuts = [0] + (np.flatnonzero(np.diff(learn.astype(np.int8))) + 1).tolist()
        conf = [{"sample": a, "law": ff["learning_law"], "learning": bool(learn[a]), "gains": {},
                 "labels": list(labels)} for a in cuts]
    conf = sorted({c["sample"]: c for c in conf}.values(), key=lambda c: c["sample"])  # one per sample, the latest
    segs = []
    for c, nxt in zip(conf, conf[1:] + [None]):
        segs.append({"law": c["law"], "start_k": int(c["sample"]),
                     "end_k": last if nxt is None else int(nxt["sample"]) - 1,
                     "learning_enabled": bool(c["learning"]), "gains": c.get("gains", {}), "labels": list(c["labels"])})
    return segs


def _events(final, reports, bag) -> dict:
    """The abnormal events of a run: held torques, unexpected publishers, stalls, overload, refused inputs and
    parameter sets, other runs' reports the recorder did not keep, what it lacked."""
    out = {}
    if final is not None and final.values.get("held"):
        out["held"] = {"samples": final.values["held"], "first_s": final.values.get("held_first_s", {})}
    if final is not None and final.values.get("intruders"):  # #12: messages of unexpected publishers, not summed
        out["intruders"] = {"messages": final.values["intruders"], "first_s": final.values.get("intruders_first_s", {})}
    stalls = (final.values.get("stalls") or {}) if final is not None else {}
    if stalls.get("count"):  # #19: the plant waited longer than core/sync/loop.py STALL_S: when, how long, for whom
        out["stalls"] = stalls
    pauses = (final.values.get("pauses") or []) if final is not None else []
    if pauses:  # #25: the plant deactivated and activated again (the run held at that sample)
        out["pauses"] = pauses
    overload = (final.values.get("overload") or {}) if final is not None else {}
    if overload.get("seconds"):  # #19: realtime seconds with more late or missed contributions than allowed
        out["overload"] = overload
    inputs = [{"node": r.node, "t": round(r.stamp_ns * 1e-9, 9), "line": r.message}
              for r in reports if r.kind == status.INPUT]
    if inputs:  # #19: a controller refused the messages of another writer than the expected one
        out["refused_inputs"] = inputs
    other = ((bag.metadata or {}).get("custom_data") or {}).get("other_runs_reports")
    if other:
        out["other_runs_reports"] = json.loads(other) if isinstance(other, str) else other
    refused = [{"node": r.node, "t": round(r.stamp_ns * 1e-9, 9), **{k: r.values.get(k) for k in ("name", "reason")}}
               for r in reports if r.kind == status.PARAMETERS and r.level >= status.WARN]
    if refused:
        out["refused_parameters"] = refused
    lacks = ((bag.metadata or {}).get("custom_data") or {}).get("lacks")
    if lacks:
        out["recorder_lacks"] = lacks
    if final is not None and final.values.get("state") in (status.STOPPED, status.FAILED):
        out["stopped"] = {"state": final.values["state"], "reason": final.values.get("reason", "")}
    return out


def setup_lines(r: RunData) -> list[str]:
    """How the run was made, from its recorded parameters and reports: segments with law and gains, period,
    pendulum, trajectory, parameter changes, events."""
    p = r.parameters
    ff = p.get(node_key(p, FEEDFORWARD_CONTROLLER) or "", {})
    plant = p.get(node_key(p, PENDULUM_PLANT) or "", {})
    lines = []
    for s in r.segments:
        gains = ", ".join(f"{k} = {v}" for k, v in s["gains"].items())
        lines.append(f"{s['start_k'] * r.dt:8.4f} - {s['end_k'] * r.dt:8.4f} s: law {s['law']}, learning "
                     f"{'on' if s['learning_enabled'] else 'off'}" + (f"; {gains}" if gains else ""))
    lines += [f"initial estimates {ff.get('initial_estimates')}"
              + (f", learning stops at {ff.get('learning_stop_time'):g} s"
                 if ff.get("learning_stop_time", -1) >= 0 else ""),
              f"dt {plant.get('dt')} s, duration {plant.get('duration')} s, integrator {plant.get('integrator')}",
              "pendulum: " + ", ".join(f"{k.split('.', 1)[1]} = {v}"
                                       for k, v in plant.items() if k.startswith("pendulum.")),
              *trajectory_lines(r.trajectory), *r.discontinuities]
    for log, node, changed in r.changes:
        lines.append(f"at t = {log * 1e-9:.4f} s {node} set " + ", ".join(f"{k} = {v}" for k, v in changed.items()))
    for key, value in r.events.items():
        lines.append(f"event {key}: {value}")
    return lines


def trajectory_lines(trajectory: list[dict] | None) -> list[str]:
    """One line per segment: from when, its type and what it is (formulas; a samples segment: its file)."""
    if not trajectory:
        return ["trajectory: not recorded"]
    return [f"trajectory segment {n} from {seg['start_s']:g} s: {seg['type']}: {_segment_text(seg)}"
            for n, seg in enumerate(trajectory, 1)]


def _segment_text(seg: dict) -> str:
    kind, p = seg["type"], seg["parameters"]
    try:
        if kind == "sines":
            joints = [[p[f"joint{i}.{a}"] for a in config.SINE_ARRAYS] for i in (1, 2)]
            return Sines.of(p["offsets"], joints, [[f"joint{i}"] * 3 for i in (1, 2)]).text()
        if kind == "hold":
            return Sines.hold(p["angles"]).text()
    except (KeyError, TypeError, IndexError, BadInput):  # not recorded whole: shown as it is
        pass
    return EQUATIONS.get(kind) or "; ".join(f"{k} {v}" for k, v in p.items())


def metrics_of(r: RunData) -> dict:
    return metrics.compute(scenario=r.scenario, law=r.law, dt=r.dt, duration=r.duration, labels=r.labels, t=r.t,
                           desired=r.desired, state=r.state, estimates=r.estimates, pendulum=r.pendulum,
                           learning_stop_time=r.learning_stop_time, starts=r.starts, diverged_at=r.diverged_at,
                           segments=r.segments, stopped_early=r.stopped_early, events=r.events or None,
                           timing=r.timing, trajectory=r.trajectory, model=r.model, acceleration=r.acceleration,
                           excitation_window=r.excitation_window)


def metrics_from_bag(path, *, salvage: bool = False) -> dict:
    """metrics.json of the run recorded in the bag at `path` (same schema as simulate's)."""
    return metrics_of(load(path, salvage=salvage))
