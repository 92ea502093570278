"""An offline `Run` (core/experiment.py) as the bag the graph would record (topics.py contract), without ROS.

Per sample k (stamp k dt_ns): joint_states (position, velocity; effort = u_{k-1}, 0 at k = 0), pd/effort
(u_PD (8)), feedforward/effort (u - u_PD), feedforward/estimates [t_k, estimates], joint_accelerations
[t_k, (27) under u_k], /clock every `clock_every` samples, desired blocks of `block` rows; and per node
one ParameterEvent with the parameters the scenario gives it (log time 0), as the nodes announce them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import topics as T
from ..core.parameters import FF, PD, PLANT, TRAJ
from . import cdr
from .params import parameter_event
from .writer import BagWriter, qos_entry

NODES = (TRAJ, PLANT, PD, FF)
# What the graph's publishers offer (nodes/common.py): RELIABLE KEEP_ALL data; desired blocks latched for late joiners.
DATA_QOS = qos_entry(history="keep_all", depth=1000)


def _offered(name: str, lookahead_blocks: int) -> list[dict]:
    if name == T.DESIRED:
        return [qos_entry(history="keep_last", depth=4 * lookahead_blocks + 4, durability="transient_local")]
    if name == "/parameter_events":
        return [qos_entry(history="keep_last", depth=1000)]
    return [DATA_QOS]


def _pd(kp, kd, desired, state) -> np.ndarray:
    """(8) for every sample at once (the same arithmetic as core.pd.pd_output)."""
    return kp * (desired[:, 0:2] - state[:, 0:2]) + kd * (desired[:, 2:4] - state[:, 2:4])


def _acceleration(plant, state, u) -> np.ndarray:
    """(27) for every sample (core.plant.acceleration, vectorised)."""
    f = u - state[:, 2:4] @ plant.dmat.T - state[:, 0:2] @ plant.kmat.T
    return f * plant.minv


def write_run(run, scenario, directory: str | Path, *, namespace: str = "", progress=None) -> dict:
    """Write `run` (of `scenario`, a core.scenario.Scenario) as a rosbag2 bag in `directory`; returns its metadata.

    Block size, lookahead and the /clock period are the scenario's (trajectory_generator's block_size,
    pendulum_plant's clock_every), so the bag has the graph's message pattern."""
    ex = run.experiment
    traj, plant = scenario.node_values(TRAJ), scenario.node_values(PLANT)
    block, clock_every, lookahead = traj["block_size"], plant["clock_every"], traj["lookahead_blocks"]
    period = T.dt_ns(ex.dt)
    ok = np.isfinite(run.state).all(axis=1) & np.isfinite(run.torque).all(axis=1)
    n = int(np.argmin(ok)) if not ok.all() else ok.size  # samples before divergence
    k = np.arange(n, dtype=np.int64)
    stamps = k * period
    t = run.t[:n]
    x, u, d, est = run.state[:n], run.torque[:n], run.desired[:n], run.estimates[:n]
    ns = namespace.rstrip("/") + "/"
    w = BagWriter(directory, library="adaptive_pendulum offline", custom_data={"scenario": ex.scenario, "source": "offline"})
    topic = {name: w.add_topic(ns + name, typ, _offered(name, lookahead)) for name, typ in T.TYPES.items() if name != T.CLOCK}
    topic[T.CLOCK] = w.add_topic("/clock", T.TYPES[T.CLOCK], _offered(T.CLOCK, lookahead))
    events = w.add_topic("/parameter_events", cdr.PARAMETER_EVENT, _offered("/parameter_events", lookahead))
    for node in NODES:
        w.write(events, 0, cdr.encode(cdr.PARAMETER_EVENT, parameter_event(ns + node, scenario.node_values(node), new=True)))
    names = list(T.JOINT_NAMES)
    held = np.vstack([np.zeros((1, 2)), u[:-1]]) if n else np.zeros((0, 2))
    upd = _pd(ex.kp, ex.kd, d, x)
    parts = [
        (T.DESIRED, None),
        (T.JOINT_STATES, lambda: cdr.joint_states(stamps, names, position=x[:, 0:2], velocity=x[:, 2:4], effort=held)),
        (T.PD_EFFORT, lambda: cdr.joint_states(stamps, names, effort=upd)),
        (T.FF_EFFORT, lambda: cdr.joint_states(stamps, names, effort=u - upd)),
        (T.ESTIMATES, lambda: cdr.multi_arrays(np.column_stack([t, est]), [(",".join(("t",) + tuple(ex.law.labels)),
                                                                          est.shape[1] + 1, est.shape[1] + 1)])),
        (T.ACCELERATION, lambda: cdr.multi_arrays(np.column_stack([t, _acceleration(ex.plant, x, u)]),
                                                  [(",".join(T.ACCELERATION_LABELS), 3, 3)])),
        (T.CLOCK, lambda: cdr.clocks(stamps[::clock_every])),
    ]
    for i, (name, make) in enumerate(parts):
        if progress:
            progress(i, len(parts), name)
        if name == T.DESIRED:
            _write_desired(w, topic[name], t, d, block)
        elif n:
            sel = stamps[::clock_every] if name == T.CLOCK else stamps
            w.write_many(topic[name], sel, make())
    return w.close()


def _write_desired(w: BagWriter, cid: int, t: np.ndarray, d: np.ndarray, block: int) -> None:
    """Blocks of `block` rows [t, th1d .. ddth2d] (the last one shorter), log time = the first row's t."""
    label = ",".join(T.DESIRED_LABELS)
    rows = np.column_stack([t, d])
    full = (rows.shape[0] // block) * block
    if full:
        data = rows[:full].reshape(-1, block * 7)
        w.write_many(cid, np.round(data[:, 0] * 1e9).astype(np.int64),
                     cdr.multi_arrays(data, [("samples", block, block * 7), (label, 7, 7)]))
    if full < rows.shape[0]:
        rest = rows[full:]
        msg = cdr.multi_arrays(rest.reshape(1, -1), [("samples", rest.shape[0], rest.size), (label, 7, 7)])
        w.write(cid, int(round(rest[0, 0] * 1e9)), msg[0].tobytes())
