"""An offline `Run` (core/experiment.py) as the bag the graph would record (wire/topics.py contract), without ROS.

Per sample k: joint_states (the measured position, velocity; effort = the applied u_{k-1}, 0 at k = 0), pd/effort
(u_PD), feedforward/effort (u_FF as the feedforward computed it: u - u_PD may differ from it in the last bit),
feedforward/estimates, joint_accelerations, /clock every `clock_every` samples, the monitors' rows
(feedforward/excitation, feedforward/lyapunov, core/monitors.py) at their rates, desired blocks of `block_size` rows;
per node one ParameterEvent with the parameters the scenario gives it (log time 0), as the nodes announce them; and on
diagnostics what the nodes report: the generator's trajectory, each configuration segment and the plant's end-of-run
report. Every value comes from the run's own logs, encoded by the topics' codecs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.analysis import monitors
from ..graph import FEEDFORWARD_CONTROLLER, PD_CONTROLLER, PENDULUM_PLANT, TRAJECTORY_GENERATOR
from ..graph import GRAPH
from ..wire import cdr, codecs, qos, status
from ..wire import topics as T
from . import BagError
from .params import parameter_event
from .writer import BagWriter, qos_entry


WINDOW = 2000  # samples per time slice of the file


def _offered(name: str, lookahead_blocks: int) -> list[dict]:
    q = qos.offered(name, lookahead_blocks)
    return [qos_entry(history=q["history"], depth=q["depth"], reliability=q["reliability"], durability=q["durability"])]


def _reports(run, n: int, period: int, clock_every: int) -> list[tuple[int, list[status.Report]]]:
    """(stamp, reports) as the nodes would have published them."""
    ex = run.experiment
    jumps = ex.schedule.discontinuities()
    out = [(0, [status.Report(TRAJECTORY_GENERATOR, status.TRAJECTORY, status.WARN if jumps else status.OK,
                              "; ".join(jumps) or "continuous joins", status.trajectory_values(ex.schedule))]),
           (0, [status.Report(PD_CONTROLLER, status.CONFIGURATION,
                              values={"sample": 0, "kp": ex.kp.tolist(), "kd": ex.kd.tolist()})])]
    for seg in ex.segments():
        if seg.start_k < n:
            out.append((seg.start_k * period, [status.Report(FEEDFORWARD_CONTROLLER, status.CONFIGURATION, values={
                "sample": seg.start_k, "law": seg.law, "learning": seg.learning, "gains": seg.gains,
                "labels": list(ex.law.labels)})]))
    diverged = run.diverged_at is not None
    last = n - 1
    values = {"state": status.DIVERGED if diverged else status.COMPLETE, "sample": n, "t": round(n * ex.dt, 9),
              "samples": ex.n_samples, "completed": n, "dt": ex.dt, "held": {}, "held_first_s": {}, "reason":
              f"diverged at t = {run.diverged_at:.4f} s" if diverged else "", "source": "offline",
              "last": {T.JOINT_STATES: last, T.ACCELERATION: last, T.CLOCK: (last // clock_every) * clock_every,
                       T.PD_EFFORT: last, T.FF_EFFORT: last, T.ESTIMATES: last}}
    if diverged:
        values["diverged_at_s"] = run.diverged_at
    out.append((last * period, [status.Report(PENDULUM_PLANT, status.RUN, status.ERROR if diverged else status.OK,
                                              values["reason"] or "run complete", values)]))
    return out


def write_run(run, scenario, directory: str | Path, *, namespace: str = "", progress=None) -> dict:
    """Write `run` (of `scenario`, a core.scenario.Scenario) as a rosbag2 bag in `directory`; returns its metadata.

    Block size, lookahead and the /clock period are the scenario's (trajectory_generator's block_size,
    pendulum_plant's clock_every), so the bag has the graph's message pattern. A write that fails (a full disk)
    is a BagError saying what the bag keeps (its complete chunks, no footer: `--salvage` reads them)."""
    writers: list[BagWriter] = []
    try:
        return _write_run(run, scenario, directory, namespace, progress, writers)
    except OSError as exc:
        kept = f"; {writers[0].abandon()}" if writers else ""
        raise BagError(f"cannot write the bag {directory}: {exc.strerror or exc}{kept}") from None


def _write_run(run, scenario, directory, namespace: str, progress, writers: list) -> dict:
    ex = run.experiment
    traj, plant = scenario.node_values(TRAJECTORY_GENERATOR), scenario.node_values(PENDULUM_PLANT)
    block, clock_every, lookahead = traj["block_size"], plant["clock_every"], traj["lookahead_blocks"]
    n = run.samples  # samples before a divergence
    k = np.arange(n, dtype=np.int64)
    x, u, d, est = run.state[:n], run.torque[:n], run.desired[:n], run.estimates[:n]
    upd, uff, acc = run.pd_torque[:n], run.ff_torque[:n], run.acceleration[:n]
    ns = namespace.rstrip("/") + "/"
    w = BagWriter(directory, library="adaptive_pendulum offline",
                  custom_data={"scenario": ex.scenario, "source": "offline"})
    writers.append(w)
    topic = {name: w.add_topic(("/" if name in (T.CLOCK, T.DIAGNOSTICS) and not namespace else ns) + name
                               if name != T.CLOCK else "/clock", typ, _offered(name, lookahead))
             for name, typ in T.TYPES.items() if name != T.PROGRESS}  # the topics the recorder records
    events = w.add_topic(T.PARAMETER_EVENTS, T.PARAMETER_EVENT_TYPE, _offered(T.PARAMETER_EVENTS, lookahead))
    for node in GRAPH:
        w.write(events, 0, cdr.encode(T.PARAMETER_EVENT_TYPE,
                                      parameter_event(ns + node, scenario.node_values(node), new=True)))
    applied = u if run.applied_torque is None else run.applied_torque[:n]  # after the plant's saturation
    held = np.vstack([np.zeros((1, 2)), applied[:-1]]) if n else np.zeros((0, 2))
    effort = codecs.Effort(ex.dt)
    clock = codecs.Clock(ex.dt)
    parts = [
        (T.JOINT_STATES, lambda: codecs.JointStates(ex.dt).encode_many(k, x, held)),
        (T.PD_EFFORT, lambda: effort.encode_many(k, upd)),
        (T.FF_EFFORT, lambda: effort.encode_many(k, uff)),
        (T.ESTIMATES, lambda: codecs.estimates(ex.dt, ex.law.labels).encode_many(k, est)),
        (T.ACCELERATION, lambda: codecs.accelerations(ex.dt).encode_many(k, acc)),
        (T.CLOCK, lambda: clock.encode_many(k[::clock_every])),
    ]
    exc, lyap = monitors.published(ex.law, scenario.node_values(FEEDFORWARD_CONTROLLER), ex.dt, d, x, est, acc)
    if exc is not None:
        parts.append((T.EXCITATION, lambda: codecs.excitation(ex.dt, ex.law.labels).encode_many(*exc)))
    if lyap is not None:
        parts.append((T.LYAPUNOV, lambda: codecs.lyapunov(ex.dt).encode_many(*lyap)))
    rows_k = {T.EXCITATION: exc[0] if exc else None, T.LYAPUNOV: lyap[0] if lyap else None}
    period = effort.period_ns
    blocks = codecs.Desired(ex.dt).encode_many(k, d, block)
    encoded = {}
    for i, (name, make) in enumerate(parts):
        if progress:
            progress(i, len(parts), name)
        encoded[name] = make() if n else None
    stamps = {name: k[::clock_every] if name == T.CLOCK else rows_k.get(name, k) for name in encoded}
    reports = _reports(run, n, period, clock_every)
    # in time order, a window of samples at a time (as a recorder writes them): a cut file loses every topic's tail
    for a in range(0, max(n, 1), WINDOW):
        b = min(a + WINDOW, n)
        for k0, data in blocks:
            if a <= k0 < b:
                w.write(topic[T.DESIRED], k0 * period, data)
        for name, data in encoded.items():
            if data is None:
                continue
            ks = stamps[name]
            sel = slice(int(np.searchsorted(ks, a)), int(np.searchsorted(ks, b)))
            if ks[sel].size:
                w.write_many(topic[name], ks[sel] * period, data[sel])
        for stamp, rs in reports:
            if a * period <= stamp < b * period or (b == n and stamp >= b * period):
                w.write(topic[T.DIAGNOSTICS], stamp, status.encode(rs, stamp))
    return w.close()
