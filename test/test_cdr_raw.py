"""Raw CDR on the hot paths: what the nodes publish without message objects, and the recorder's sample times."""

from __future__ import annotations

import numpy as np
import pytest

from adaptive_pendulum.wire import cdr, codecs
from adaptive_pendulum.wire import topics as T


def _strict(raw: bytes, type_name: str):
    """rosbags' CDR reader, strict about every length and alignment. (rclpy's serialize_message cannot be the
    reference: it leaves padding bytes uninitialised and appends junk, ros-notes.)"""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw, type_name)


@pytest.mark.parametrize("counts", [(2, 2, 2), (0, 0, 2), (3, 0, 1)])
def test_joint_state_packer_is_rclpys_serialization(counts):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    rng = np.random.default_rng(sum(counts))
    arrays = [rng.normal(size=n) for n in counts]
    pack = cdr.joint_state_packer(T.JOINT_NAMES, position=counts[0], velocity=counts[1], effort=counts[2])
    ns = 12_345_678_901
    raw = pack(ns, *[a for a in arrays if a.size])
    msg = JointState(name=list(T.JOINT_NAMES), position=arrays[0].tolist(), velocity=arrays[1].tolist(),
                     effort=arrays[2].tolist())
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    strict = _strict(raw, T.TYPES[T.JOINT_STATES])
    assert strict.name == list(T.JOINT_NAMES) and np.array_equal(strict.effort, arrays[2])
    back = deserialize_message(raw, JointState)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 345_678_901)
    assert list(back.name) == list(T.JOINT_NAMES)
    for got, want in zip((back.position, back.velocity, back.effort), arrays):
        assert np.array_equal(np.asarray(got), want)
    assert cdr.joint_state_fields(raw) == (ns, *(tuple(a) for a in arrays))


def test_multi_array_packer_and_clock_bytes_are_rclpys_serialization():
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from std_msgs.msg import MultiArrayDimension

    row = np.array([0.25, 1.5, -2.0, 0.8, 1e-9])
    labels = ("t", "I1", "I2", "b", "k")
    raw = codecs.estimates(0.25, labels[1:]).encode(1, row[1:])  # the estimates codec: [t_k, estimates]
    assert np.array_equal(_strict(raw, T.TYPES[T.ESTIMATES]).data, row)
    want = Float64MultiArray(data=row.tolist())
    want.layout.dim = [MultiArrayDimension(label=",".join(labels), size=5, stride=5)]  # the documented layout
    back = deserialize_message(raw, Float64MultiArray)
    assert back.layout == want.layout and np.array_equal(back.data, row)  # the layout the analysis reads
    assert cdr.multi_array_data(raw) == tuple(row)
    assert _strict(cdr.clock_bytes(3_000_200_000), T.TYPES[T.CLOCK]).clock.nanosec == 200_000
    assert deserialize_message(cdr.clock_bytes(3_000_200_000), Clock).clock.nanosec == 200_000


def test_sample_time_reader_follows_each_rows_layout_and_rejects_bad_times():
    """The recorder's log times: a stream's cached row head must not outlive a change of layout."""
    def row(values, label="t,I1,I2,b,k"):
        values = np.asarray(values, dtype=float)
        return cdr.multi_arrays(values[None, :], [(label, values.size, values.size)])[0].tobytes()

    time_of = cdr.sample_time_reader(T.TYPES[T.ESTIMATES])
    assert time_of(row([0.1, 1, 1, 0.8, 0.8])) == 100_000_000
    assert time_of(row([0.2, 1, 1, 0.8, 0.8])) == 200_000_000  # cached head
    assert time_of(row([0.3, 2.0, 3.0])) == 300_000_000  # fewer elements: a new head
    assert time_of(row([0.4, 2.0, 3.0], label="t,x,y")) == 400_000_000  # another label, same length
    assert time_of(row([0.5, 1, 1, 0.8, 0.8])) == 500_000_000
    for bad in (row([float("nan"), 1.0]), row([-0.1, 1.0]), row([float("inf")]), row([0.6, 1.0])[:-12], b"\x00\x01"):
        assert time_of(bad) is None
    assert time_of(row([0.7, 1.0])) == 700_000_000
    stamp_of = cdr.sample_time_reader(T.TYPES[T.JOINT_STATES])
    js = cdr.joint_states(np.array([12_345_678_901]), T.JOINT_NAMES, position=np.zeros((1, 2)))[0].tobytes()
    assert stamp_of(js) == 12_345_678_901
    assert stamp_of(js[:8]) is None
    assert cdr.sample_time_reader(T.PARAMETER_EVENT_TYPE)(js) is None



def test_joint_state_reader_equals_the_full_parse_across_layout_changes():
    """The nodes' cached reader: any change of names, lengths or padding falls back to the full parse."""
    read = cdr.joint_state_reader()
    rng = np.random.default_rng(7)
    streams = [(T.JOINT_NAMES, (2, 2, 2)), (T.JOINT_NAMES, (0, 0, 2)), (("a", "bee"), (2, 2, 2)),
               (T.JOINT_NAMES, (3, 1, 0))]
    for names, counts in streams + streams[:1]:
        pack = cdr.joint_state_packer(names, position=counts[0], velocity=counts[1], effort=counts[2])
        for k in range(3):
            raw = pack(k * 100_000 + 7, *[rng.normal(size=n) for n in counts if n])
            assert read(raw) == cdr.joint_state_fields(raw)
    junk = bytearray(raw)
    junk[17] = 0x90  # a padding byte (as rclpy's serializer leaves them): the same values
    assert read(bytes(junk)) == cdr.joint_state_fields(raw)
    assert read(raw) == cdr.joint_state_fields(raw)
    with pytest.raises(ValueError, match="malformed JointState"):
        read(raw[:30])
