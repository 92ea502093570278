"""CDR (little endian, XCDR1 as rmw_fastrtps writes it) of the graph's messages: one at a time on the nodes' hot
path, many at a time with numpy for bags.

JointState, Float64MultiArray and Clock have a fixed byte layout once the names and array lengths are fixed, so
n messages are one (n, size) uint8 array; decoding reads the layout of the first message and slices the columns
of all. Other types (ParameterEvent, DiagnosticArray) go through mcap_ros2's dynamic CDR codec.
`sample_time_reader` gives a raw message's simulated time without decoding it fully. codecs.py builds one
codec per topic from these.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..core.errors import BadInput
from .topics import CLOCK_TYPE as CLOCK
from .topics import DIAGNOSTIC_TYPE as DIAGNOSTIC_ARRAY
from .topics import JOINT_STATE_TYPE as JOINT_STATE
from .topics import MULTI_ARRAY_TYPE as MULTI_ARRAY
from .definitions import definition

HEADER = b"\x00\x01\x00\x00"  # CDR_LE encapsulation


class CdrError(BadInput):
    """Bytes that are not the expected message; one line naming the topic or type."""


class _Layout:
    """Builds a fixed layout: where each scalar and array lives in the message (offsets after the header)."""

    def __init__(self):
        self.buf = bytearray()
        self.fields: dict[str, tuple[int, int]] = {}  # name -> (offset of first float64, count)

    def align(self, n: int):
        self.buf += b"\x00" * (-len(self.buf) % n)

    def u32(self, v: int):
        self.align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int):
        self.align(4)
        self.buf += struct.pack("<i", v)

    def string(self, s: str):
        b = s.encode() + b"\x00"
        self.u32(len(b))
        self.buf += b

    def f64s(self, name: str, count: int):
        self.u32(count)
        if count:
            self.align(8)
        self.fields[name] = (len(self.buf), count)
        self.buf += b"\x00" * (8 * count)

    def array(self, n: int) -> np.ndarray:
        row = np.frombuffer(HEADER + bytes(self.buf), dtype=np.uint8)
        return np.repeat(row[None, :], n, axis=0)


def _put_f64(out: np.ndarray, offset: int, values: np.ndarray) -> None:
    v = np.ascontiguousarray(values, dtype="<f8")
    out[:, 4 + offset:4 + offset + 8 * v.shape[1]] = v.view(np.uint8).reshape(v.shape[0], -1)


def _put_stamp(out: np.ndarray, offset: int, stamps_ns: np.ndarray) -> None:
    s = np.asarray(stamps_ns, dtype=np.int64)
    pair = np.empty((s.size, 2), dtype="<u4")
    pair[:, 0] = (s // 1_000_000_000).astype(np.uint32)
    pair[:, 1] = (s % 1_000_000_000).astype(np.uint32)
    out[:, 4 + offset:4 + offset + 8] = pair.view(np.uint8).reshape(s.size, 8)


def _joint_state_layout(names, counts: dict[str, int], frame_id: str = "") -> _Layout:
    lay = _Layout()
    lay.i32(0), lay.u32(0), lay.string(frame_id)
    lay.u32(len(names))
    for nm in names:
        lay.string(nm)
    for key in ("position", "velocity", "effort"):
        lay.f64s(key, counts[key])
    return lay


def _multi_array_layout(dims: list[tuple[str, int, int]], count: int) -> _Layout:
    lay = _Layout()
    lay.u32(len(dims))
    for label, size, stride in dims:
        lay.string(label), lay.u32(size), lay.u32(stride)
    lay.u32(0)  # data_offset
    lay.f64s("data", count)
    return lay


def joint_states(stamps_ns, names, *, position=None, velocity=None, effort=None, frame_id: str = "") -> np.ndarray:
    """n JointState messages (n, size) uint8: each of position/velocity/effort is (n, len(names)) or None (empty)."""
    n = len(stamps_ns)
    arrays = {"position": position, "velocity": velocity, "effort": effort}
    lay = _joint_state_layout(names, {k: 0 if a is None else np.shape(a)[1] for k, a in arrays.items()}, frame_id)
    out = lay.array(n)
    _put_stamp(out, 0, stamps_ns)
    for key, a in arrays.items():
        if a is not None:
            _put_f64(out, lay.fields[key][0], np.asarray(a, float).reshape(n, -1))
    return out


def multi_arrays(data: np.ndarray, dims: list[tuple[str, int, int]]) -> np.ndarray:
    """n Float64MultiArray messages with the same layout dims [(label, size, stride)] and data (n, count)."""
    data = np.asarray(data, float)
    lay = _multi_array_layout(dims, data.shape[1])
    out = lay.array(data.shape[0])
    _put_f64(out, lay.fields["data"][0], data)
    return out


def clocks(stamps_ns) -> np.ndarray:
    lay = _Layout()
    lay.i32(0), lay.u32(0)
    out = lay.array(len(stamps_ns))
    _put_stamp(out, 0, stamps_ns)
    return out


# -- one message at a time, for publishing raw (the nodes' hot path: no message object, no conversion) ----------

_STAMP = struct.Struct("<iI")  # header.stamp / Clock: sec (int32), nanosec (uint32)


def joint_state_packer(names, *, position: int = 0, velocity: int = 0, effort: int = 0, frame_id: str = ""):
    """pack(stamp_ns, *arrays) -> CDR bytes of a JointState with these names and sequence lengths; `arrays` are
    the non-empty ones of position, velocity, effort, in that order."""
    lay = _joint_state_layout(names, {"position": position, "velocity": velocity, "effort": effort}, frame_id)
    template = HEADER + bytes(lay.buf)
    slots = [(4 + off, struct.Struct(f"<{n}d")) for off, n in lay.fields.values() if n]

    def pack(stamp_ns: int, *arrays) -> bytes:
        buf = bytearray(template)
        _STAMP.pack_into(buf, 4, *divmod(stamp_ns, 1_000_000_000))
        for (off, st), values in zip(slots, arrays):
            st.pack_into(buf, off, *values)
        return bytes(buf)

    return pack


def multi_array_packer(dims: list[tuple[str, int, int]], count: int):
    """pack(values) -> CDR bytes of a Float64MultiArray with this layout and `count` data elements."""
    lay = _multi_array_layout(dims, count)
    template = HEADER + bytes(lay.buf)
    off, st = 4 + lay.fields["data"][0], struct.Struct(f"<{count}d")

    def pack(values) -> bytes:
        buf = bytearray(template)
        st.pack_into(buf, off, *values)
        return bytes(buf)

    return pack


def clock_bytes(stamp_ns: int) -> bytes:
    """CDR bytes of a rosgraph_msgs/Clock."""
    return HEADER + _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))


# -- decoding ------------------------------------------------------------------------------------------------

class _Cursor:
    def __init__(self, mv, start: int = 4):
        self.mv, self.p = mv, start

    def align(self, n: int):
        self.p += -(self.p - 4) % n

    def u32(self) -> int:
        self.align(4)
        (v,) = struct.unpack_from("<I", self.mv, self.p)
        self.p += 4
        return v

    def string(self) -> str:
        n = self.u32()
        s = bytes(self.mv[self.p:self.p + n - 1]).decode()
        self.p += n
        return s

    def f64s(self) -> tuple[int, int, int]:
        """(byte offset, count, offset of the count word) of a float64 sequence."""
        n = self.u32()
        at = self.p - 4
        if n:
            self.align(8)
        off = self.p
        self.p += 8 * n
        return off, n, at


@dataclass
class Decoded:
    """Columns of n same-layout messages."""

    stamp_ns: np.ndarray | None = None
    names: list[str] | None = None
    arrays: dict[str, np.ndarray] | None = None
    labels: list[str] | None = None  # Float64MultiArray dimension labels
    sizes: list[int] | None = None


def _rows(lengths: np.ndarray, blob: bytes, topic: str) -> np.ndarray:
    if lengths.size == 0:
        raise CdrError(f"no messages on {topic}")
    if np.any(lengths != lengths[0]):
        raise CdrError(f"messages on {topic} do not all have one layout (sizes {sorted(set(lengths.tolist()))[:4]})")
    if len(blob) < 4 or blob[:4] != HEADER:
        raise CdrError(f"messages on {topic} are not little-endian CDR")
    return np.frombuffer(blob, dtype=np.uint8).reshape(lengths.size, int(lengths[0]))


def _f64(rows: np.ndarray, off: int, n: int) -> np.ndarray:
    return np.ascontiguousarray(rows[:, off:off + 8 * n]).view("<f8").reshape(rows.shape[0], n)


def _check_same(rows: np.ndarray, at: int, topic: str):
    """The count word at `at` must be the same in every message (same layout, not just same size)."""
    col = rows[:, at:at + 4]
    if np.any(col != col[0]):
        raise CdrError(f"messages on {topic} do not all have one layout")


def decode_joint_states(lengths: np.ndarray, blob: bytes, topic: str) -> Decoded:
    rows = _rows(lengths, blob, topic)
    c = _Cursor(memoryview(rows[0]))
    c.p += 8
    c.string()
    names = [c.string() for _ in range(c.u32())]
    arrays = {}
    for key in ("position", "velocity", "effort"):
        off, n, at = c.f64s()
        _check_same(rows, at, topic)
        arrays[key] = _f64(rows, off, n)
    st = np.ascontiguousarray(rows[:, 4:12]).view("<u4").reshape(-1, 2).astype(np.int64)
    return Decoded(stamp_ns=st[:, 0] * 1_000_000_000 + st[:, 1], names=names, arrays=arrays)


def decode_multi_arrays(lengths: np.ndarray, blob: bytes, topic: str) -> Decoded:
    rows = _rows(lengths, blob, topic)
    c = _Cursor(memoryview(rows[0]))
    labels, sizes = [], []
    for _ in range(c.u32()):
        labels.append(c.string())
        sizes.append(c.u32())
        c.u32()
    c.u32()
    off, n, at = c.f64s()
    _check_same(rows, at, topic)
    return Decoded(arrays={"data": _f64(rows, off, n)}, labels=labels, sizes=sizes)


def _multi_array_data_at(data) -> tuple[int, int]:
    """(byte offset, count) of a raw Float64MultiArray's data: past the layout's dims and data_offset."""
    c = _Cursor(data)
    for _ in range(c.u32()):
        c.string()
        c.p += 8
    c.u32()
    off, n, _ = c.f64s()
    return off, n


_F64 = struct.Struct("<d")


def _stamp_time(data) -> int | None:
    try:
        sec, nsec = _STAMP.unpack_from(data, 4)
    except struct.error:
        return None
    t = sec * 1_000_000_000 + nsec
    return t if t >= 0 else None


def _row_time_reader():
    """Element 0 of a Float64MultiArray; a stream's rows share their layout, so its head is parsed once and compared."""
    head, off = b"", 0

    def time_of(data) -> int | None:
        nonlocal head, off
        try:
            if not (off and data.startswith(head)):
                at, n = _multi_array_data_at(data)
                if n == 0:
                    return None
                head, off = bytes(data[:at]), at
            t = int(round(_F64.unpack_from(data, off)[0] * 1e9))
        except (struct.error, UnicodeDecodeError, IndexError, ValueError, OverflowError):
            return None
        return t if t >= 0 else None

    return time_of


def multi_array_reader():
    """For one stream of raw Float64MultiArrays: data -> (labels of the last dimension, data); the layout is parsed
    again only when it changes (a law switch changes the estimates' labels)."""
    head, labels, at, n = b"", (), 0, 0

    def read(data) -> tuple[tuple[str, ...], tuple]:
        nonlocal head, labels, at, n
        try:
            if not (head and data.startswith(head)):
                c = _Cursor(data)
                names = []
                for _ in range(c.u32()):
                    names.append(c.string())
                    c.p += 8
                c.u32()
                at, n, _ = c.f64s()
                head, labels = bytes(data[:at]), tuple(names[-1].split(",")) if names else ()
            return labels, struct.unpack_from(f"<{n}d", data, at)
        except (struct.error, UnicodeDecodeError, IndexError):
            raise ValueError(f"malformed Float64MultiArray ({len(data)} bytes)") from None

    return read


def sample_time_reader(type_name: str):
    """A function giving the simulated time (ns) a raw CDR message belongs to: a stamp (JointState, Clock,
    DiagnosticArray) or element 0 (Float64MultiArray); None where it has no valid (non-negative) one. One per stream."""
    if type_name in (JOINT_STATE, CLOCK, DIAGNOSTIC_ARRAY):
        return _stamp_time
    if type_name == MULTI_ARRAY:
        return _row_time_reader()
    return lambda data: None


# -- other types through mcap_ros2 ---------------------------------------------------------------------------

def _codec(type_name: str, encode: bool):
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    table = (serialize_dynamic if encode else generate_dynamic)(type_name, definition(type_name))
    return table[type_name]


_CODECS: dict[tuple[str, bool], object] = {}


def encode(type_name: str, msg) -> bytes:
    """CDR bytes of a message given as nested dicts (or objects with the fields as attributes), padded with zeros
    to a multiple of 4 bytes as the middleware delivers (and a recorder stores) every message."""
    key = (type_name, True)
    if key not in _CODECS:
        _CODECS[key] = _codec(type_name, True)
    data = bytes(_CODECS[key](msg))
    return data + b"\x00" * (-len(data) % 4)


def decode(type_name: str, data):
    key = (type_name, False)
    if key not in _CODECS:
        _CODECS[key] = _codec(type_name, False)
    return _CODECS[key](bytes(data))


# -- one raw message, for the nodes' hot path (no message object) -------------------------------------------

def _joint_state_shape(data):
    """(length, constant segments [(at, bytes)], values Struct from byte 4, counts) of one raw JointState."""
    try:
        c = _Cursor(data, 12)
        c.string()  # header.frame_id
        for _ in range(c.u32()):
            c.string()
        segments, fmt, start, counts = [], "<iI", 12, []
        for _ in range(3):
            off, n, _ = c.f64s()
            segments.append((start, bytes(data[start:off])))
            fmt += f"{off - start}x{n}d"
            start = off + 8 * n
            counts.append(n)
        if start > len(data):
            raise IndexError
    except (struct.error, UnicodeDecodeError, IndexError):
        raise ValueError(f"malformed JointState ({len(data)} bytes)") from None
    return len(data), tuple(segments), struct.Struct(fmt), tuple(counts)


def _joint_state_values(shape, data) -> tuple[int, tuple, tuple, tuple]:
    v = shape[2].unpack_from(data, 4)
    np_, nv, _ = shape[3]
    return v[0] * 1_000_000_000 + v[1], v[2:2 + np_], v[2 + np_:2 + np_ + nv], v[2 + np_ + nv:]


def joint_state_fields(data) -> tuple[int, tuple, tuple, tuple]:
    """A raw JointState: (stamp ns, position, velocity, effort) read straight from its CDR bytes."""
    return _joint_state_values(_joint_state_shape(data), data)


def joint_state_reader():
    """A joint_state_fields for one stream: its messages share names and sequence lengths, so the layout is parsed
    once and later messages are checked byte for byte against its constant parts and read with one Struct."""
    shape = None

    def fields(data) -> tuple[int, tuple, tuple, tuple]:
        nonlocal shape
        if shape is not None and len(data) == shape[0]:
            (a0, b0), (a1, b1), (a2, b2) = shape[1]
            if data.startswith(b0, a0) and data.startswith(b1, a1) and data.startswith(b2, a2):
                return _joint_state_values(shape, data)
        shape = _joint_state_shape(data)  # raises ValueError on a malformed message
        return _joint_state_values(shape, data)

    return fields


def multi_array_data(data) -> tuple:
    """The data of a raw Float64MultiArray, read straight from its CDR bytes."""
    try:
        off, n = _multi_array_data_at(data)
        return struct.unpack_from(f"<{n}d", data, off)
    except (struct.error, UnicodeDecodeError, IndexError):
        raise ValueError(f"malformed Float64MultiArray ({len(data)} bytes)") from None
