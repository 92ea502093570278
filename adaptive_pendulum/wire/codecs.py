"""One codec per topic of the contract (topics.py): encode(k, ...) -> CDR bytes, decode(data) -> the sample.

Each codec is bound to the control period, so a message's sample index k and its stamp or row time agree
everywhere. The nodes use encode/decode one message at a time (raw, no message objects, on the hot path);
bags use encode_many / decode_many on numpy arrays. Decoding a malformed message raises CdrError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cdr
from .topics import ACCELERATION_LABELS, DESIRED_LABELS, JOINT_NAMES, MULTI_ARRAY_TYPE, dt_ns, sample_of
from ..core.analysis.excitation import value_labels
from ..core.analysis.lyapunov import LABELS


class _Codec:
    def __init__(self, dt: float):
        self.dt = float(dt)
        self.period_ns = dt_ns(dt)

    def k_of_time(self, t: float) -> int:
        return sample_of(int(round(t * 1e9)), self.period_ns)

    def k_of_times(self, t: np.ndarray, topic: str) -> np.ndarray:
        """Sample indices of row times (s); they must lie on the grid k dt."""
        ticks = np.asarray(t, dtype=float) / self.dt
        k = np.rint(ticks).astype(np.int64)
        if np.any(np.abs(ticks - k) > 1e-3) or np.any(k < 0):
            raise cdr.CdrError(f"{topic}: sample times are not on the grid k dt (dt = {self.dt:g} s)")
        return k

    def k_of_stamps(self, ns: np.ndarray, topic: str) -> np.ndarray:
        ticks = np.asarray(ns, dtype=np.int64) / self.period_ns
        k = np.rint(ticks).astype(np.int64)
        if np.any(np.abs(ticks - k) > 1e-3) or np.any(k < 0):
            raise cdr.CdrError(f"{topic}: stamps are not on the grid k dt (dt = {self.dt:g} s)")
        return k


class JointStates(_Codec):
    """joint_states: stamp t_k, position and velocity of both joints, effort = the u held over the last period."""

    def __init__(self, dt: float):
        super().__init__(dt)
        self._pack = cdr.joint_state_packer(JOINT_NAMES, position=2, velocity=2, effort=2)
        self._read = cdr.joint_state_reader()

    def encode(self, k: int, x, u_prev) -> bytes:
        return self._pack(k * self.period_ns, x[0:2], x[2:4], u_prev)

    def decode(self, data) -> tuple[int, np.ndarray]:
        """(k, x = [th1, th2, dth1, dth2]); a message without 2 positions and 2 velocities is an error."""
        ns, position, velocity, _ = self._read(data)
        if len(position) != 2 or len(velocity) != 2:
            raise cdr.CdrError(f"a joint_states message has {len(position)} positions and {len(velocity)} velocities, "
                               "expected 2 each")
        return sample_of(ns, self.period_ns), np.array(position + velocity, dtype=float)

    def encode_many(self, k: np.ndarray, x: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        return cdr.joint_states(np.asarray(k, np.int64) * self.period_ns, list(JOINT_NAMES), position=x[:, 0:2],
                                velocity=x[:, 2:4], effort=u_prev)

    def decode_many(self, sizes: np.ndarray, blob: bytes, topic: str) -> tuple[np.ndarray, np.ndarray]:
        """(k (n,), x (n, 4)) of same-layout messages."""
        d = cdr.decode_joint_states(sizes, blob, topic)
        pos, vel = d.arrays["position"], d.arrays["velocity"]
        if pos.shape[1] != 2 or vel.shape[1] != 2:
            raise cdr.CdrError(f"{topic}: expected position and velocity of 2 joints, "
                               f"got {pos.shape[1]} and {vel.shape[1]}")
        return self.k_of_stamps(d.stamp_ns, topic), np.hstack([pos, vel])


class Effort(_Codec):
    """pd/effort, feedforward/effort: stamp t_k, effort = the contribution to sample k's torque."""

    def __init__(self, dt: float):
        super().__init__(dt)
        self._pack = cdr.joint_state_packer(JOINT_NAMES, effort=2)
        self._read = cdr.joint_state_reader()

    def encode(self, k: int, u) -> bytes:
        return self._pack(k * self.period_ns, u)

    def decode(self, data) -> tuple[int, tuple]:
        ns, _, _, effort = self._read(data)
        return sample_of(ns, self.period_ns), effort

    def encode_many(self, k: np.ndarray, u: np.ndarray) -> np.ndarray:
        return cdr.joint_states(np.asarray(k, np.int64) * self.period_ns, list(JOINT_NAMES), effort=u)


class Rows(_Codec):
    """A Float64MultiArray holding one row [t_k, values...] labelled "t,<labels>" (estimates, accelerations)."""

    def __init__(self, dt: float, labels):
        super().__init__(dt)
        self.labels = tuple(labels)
        head = ("t",) + self.labels
        self._dims = [(",".join(head), len(head), len(head))]
        self._pack = cdr.multi_array_packer(self._dims, len(head))
        self._row = np.empty(len(head))

    def encode(self, k: int, values) -> bytes:
        self._row[0] = k * self.dt
        self._row[1:] = values
        return self._pack(self._row)

    def decode(self, data) -> tuple[int, tuple]:
        row = cdr.multi_array_data(data)
        if not row:
            raise cdr.CdrError("a Float64MultiArray row without its sample time")
        return self.k_of_time(row[0]), row[1:]

    def encode_many(self, k: np.ndarray, values: np.ndarray) -> np.ndarray:
        t = np.asarray(k, np.int64) * self.dt
        return cdr.multi_arrays(np.column_stack([t, values]), self._dims)


def estimates(dt: float, labels) -> Rows:
    """feedforward/estimates: [t_k, the estimates in force for sample k's output]."""
    return Rows(dt, labels)


def excitation(dt: float, labels) -> Rows:
    """feedforward/excitation: [t_k, min eigenvalue(s), least-excited direction in the law's `labels`]."""

    return Rows(dt, value_labels(labels))


def lyapunov(dt: float) -> Rows:
    """feedforward/lyapunov: [t_k, V, X^T P X, Phi^T Gamma^-1 Phi] of (20)."""

    return Rows(dt, LABELS)


def accelerations(dt: float) -> Rows:
    """joint_accelerations: [t_k, ddth1, ddth2], (27) at the start of sample k under u_k."""
    return Rows(dt, ACCELERATION_LABELS[1:])


class Progress:
    """recorder/progress: a member's progress, [t] of the last sample it holds of every per-sample topic; the
    layout's label names the member ("t@mcap_recorder"). A few messages a second: decoded the plain way."""

    def __init__(self, node: str = ""):
        self._pack = cdr.multi_array_packer([(f"t@{node}", 1, 1)], 1)
        self._row = np.empty(1)

    def encode(self, t_ns: int) -> bytes:
        self._row[0] = t_ns * 1e-9
        return self._pack(self._row)

    @staticmethod
    def decode(data, period_ns: int) -> tuple[str, int]:
        """(member, k); a message that is not a progress row is an error."""
        msg = cdr.decode(MULTI_ARRAY_TYPE, data)
        dims = msg.layout.dim
        if len(msg.data) != 1 or not dims or not dims[0].label.startswith("t@"):
            raise cdr.CdrError("a recorder/progress message is one row [t] labelled 't@<node>'")
        return dims[0].label[2:], sample_of(int(round(msg.data[0] * 1e9)), period_ns)


@dataclass
class LabelledRows:
    """Rows of a Float64MultiArray topic decoded in bulk: the sample index of each, its values, their labels."""

    k: np.ndarray
    values: np.ndarray
    labels: tuple[str, ...]
    order: np.ndarray  # index of each row's message on its topic (file order)


def decode_rows(codec: _Codec, sizes: np.ndarray, blob: bytes, topic: str) -> list[LabelledRows]:
    """Every row of a labelled Float64MultiArray topic, one group per layout (a law switch changes the labels)."""
    out = []
    ends = np.cumsum(sizes)
    starts = ends - sizes
    for size in np.unique(sizes):
        idx = np.flatnonzero(sizes == size)
        part = blob if idx.size == sizes.size else b"".join(blob[a:a + size] for a in starts[idx].tolist())
        d = cdr.decode_multi_arrays(np.full(idx.size, size), part, topic)
        if not d.labels:
            raise cdr.CdrError(f"{topic}: Float64MultiArray without a layout (expected labelled dimensions)")
        names = d.labels[-1].split(",")
        data = d.arrays["data"]
        if not names or names[0] != "t" or data.shape[1] % len(names):
            raise cdr.CdrError(f"{topic}: rows labelled {names} do not start with t or do not divide the data")
        rows = data.reshape(-1, len(names))
        per = data.shape[1] // len(names)
        out.append(LabelledRows(codec.k_of_times(rows[:, 0], topic), rows[:, 1:], tuple(names[1:]),
                                np.repeat(idx, per)))
    return out


class Desired(_Codec):
    """desired: a block of rows [t_k, th1d, th2d, dth1d, dth2d, ddth1d, ddth2d] for samples k0 .. k0 + n - 1."""

    LABEL = ",".join(DESIRED_LABELS)

    def encode(self, k0: int, rows: np.ndarray) -> bytes:
        n = rows.shape[0]
        t = (k0 + np.arange(n)) * self.dt
        data = np.column_stack([t, rows])
        return cdr.multi_arrays(data.reshape(1, -1), [("samples", n, n * 7), (self.LABEL, 7, 7)])[0].tobytes()

    def decode(self, data) -> tuple[int, np.ndarray]:
        """(k0, rows (n, 6)) of a block."""
        values = np.asarray(cdr.multi_array_data(data), dtype=float)
        if values.size == 0 or values.size % 7:
            raise cdr.CdrError(f"a desired block of {values.size} values is not rows of 7")
        rows = values.reshape(-1, 7)
        return self.k_of_time(rows[0, 0]), np.ascontiguousarray(rows[:, 1:7])

    def encode_many(self, k: np.ndarray, rows: np.ndarray, block: int) -> list[tuple[int, bytes]]:
        """Blocks of `block` rows (the last one shorter): [(first sample, bytes)]."""
        out = []
        k = np.asarray(k, np.int64)
        full = (k.size // block) * block
        if full:
            data = np.column_stack([k[:full] * self.dt, rows[:full]]).reshape(-1, block * 7)
            msgs = cdr.multi_arrays(data, [("samples", block, block * 7), (self.LABEL, 7, 7)])
            out += [(int(k[i * block]), msgs[i].tobytes()) for i in range(msgs.shape[0])]
        if full < k.size:
            out.append((int(k[full]), self.encode(int(k[full]), rows[full:])))
        return out


class Clock(_Codec):
    """clock: rosgraph_msgs/Clock at t_k."""

    def encode(self, k: int) -> bytes:
        return cdr.clock_bytes(k * self.period_ns)

    def decode(self, data) -> int:
        t = cdr.sample_time_reader(cdr.CLOCK)(data)
        if t is None:
            raise cdr.CdrError("a malformed Clock message")
        return sample_of(t, self.period_ns)

    def encode_many(self, k: np.ndarray) -> np.ndarray:
        return cdr.clocks(np.asarray(k, np.int64) * self.period_ns)
