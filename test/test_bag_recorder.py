"""mcap_recorder against a stand-in publisher (this file run as a script): counts, rosbags/mcap readers, SIGINT,
SIGKILL.

`python test/test_bag_recorder.py N [RATE]` publishes N samples of the graph's contract topics (joint_states,
pd/effort, feedforward/effort, feedforward/estimates, joint_accelerations, /clock every 10th, desired blocks
of 100) as a node named pendulum_plant with dt, duration and kp parameters (kp set to [30, 30] half way), and
prints the published counts as JSON on its last line. RATE samples/s (0: as fast as possible).
"""

from __future__ import annotations

import collections
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve()
PY = sys.executable


def publish(n: int, rate: float) -> None:
    import numpy as np
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from builtin_interfaces.msg import Time
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from adaptive_pendulum.wire import topics as T

    def rows_message(labels, rows):
        """A Float64MultiArray in the contract's layout: ("samples", n) x (labels, m), or (labels, m) for one row."""
        rows = np.asarray(rows, dtype=float)
        msg = Float64MultiArray(data=rows.ravel().tolist())
        m = rows.shape[-1]
        dims = [MultiArrayDimension(label=",".join(labels), size=m, stride=m)]
        if rows.ndim == 2:
            dims.insert(0, MultiArrayDimension(label="samples", size=rows.shape[0], stride=rows.size))
        msg.layout.dim = dims
        return msg

    def stamp(k, period_ns):
        return Time(sec=k * period_ns // 1_000_000_000, nanosec=k * period_ns % 1_000_000_000)

    rclpy.init()
    node = Node("pendulum_plant")
    node.declare_parameter("dt", 1e-4)
    node.declare_parameter("duration", (n - 1) * 1e-4)
    node.declare_parameter("kp", [25.0, 25.0])
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1000)
    latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = {name: node.create_publisher(JointState if "JointState" in typ
                                        else Clock if "Clock" in typ else Float64MultiArray,
                                        name, latched if name == T.DESIRED else qos) for name, typ in T.TYPES.items()
            if name not in (T.DIAGNOSTICS, T.PROGRESS)}  # the recorder's own progress is not recorded
    deadline = time.monotonic() + 20
    while pubs[T.JOINT_STATES].get_subscription_count() < 1 or pubs[T.DESIRED].get_subscription_count() < 1:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            print("no subscriber", file=sys.stderr)
            sys.exit(3)
    time.sleep(0.5)
    counts = collections.Counter()
    period = 100_000
    t0 = time.monotonic()
    for k in range(n):
        if k % 100 == 0:
            m = min(100, n - k)
            ts = (k + np.arange(m)) * 1e-4
            pubs[T.DESIRED].publish(rows_message(T.DESIRED_LABELS,
                                                 np.column_stack([ts] + [ts * i for i in range(1, 7)])))
            counts[T.DESIRED] += 1
        st = stamp(k, period)
        if k % 10 == 0:
            pubs[T.CLOCK].publish(Clock(clock=st))
            counts[T.CLOCK] += 1
        for name in (T.JOINT_STATES, T.PD_EFFORT, T.FF_EFFORT):
            msg = JointState()
            msg.header.stamp = st
            msg.name = list(T.JOINT_NAMES)
            msg.effort = [float(k), -float(k)]
            if name == T.JOINT_STATES:
                msg.position, msg.velocity = [k * 1e-3, 1.0], [0.5, -0.5]
            pubs[name].publish(msg)
            counts[name] += 1
        pubs[T.ESTIMATES].publish(rows_message(("t", "I1", "I2", "b", "k"), np.array([k * 1e-4, 1.0, 1.0, 0.8, 0.8])))
        pubs[T.ACCELERATION].publish(rows_message(T.ACCELERATION_LABELS, np.array([k * 1e-4, 0.1, 0.2])))
        counts[T.ESTIMATES] += 1
        counts[T.ACCELERATION] += 1
        if k % 1000 == 999:  # the monitors at their default rates (10 Hz, 100 Hz at 0.1 ms)
            pubs[T.EXCITATION].publish(rows_message(("t", "min_eigenvalue", "I1", "I2", "b", "k"),
                                                    np.array([k * 1e-4, 2.0, 0.0, 0.0, 0.0, 1.0])))
            counts[T.EXCITATION] += 1
        if k % 100 == 0:
            pubs[T.LYAPUNOV].publish(rows_message(("t", "V", "V_error", "V_parameters"),
                                                  np.array([k * 1e-4, 0.1, 0.0, 0.1])))
            counts[T.LYAPUNOV] += 1
        if rate > 0:
            ahead = (k + 1) / rate - (time.monotonic() - t0)
            if ahead > 0:
                time.sleep(ahead)
        if k % 500 == 0:
            rclpy.spin_once(node, timeout_sec=0)
        if k == n // 2:  # a set during the run: a ParameterEvent with changed_parameters
            from rclpy.parameter import Parameter
            node.set_parameters([Parameter("kp", value=[30.0, 30.0])])
    wall = time.monotonic() - t0
    from rclpy.duration import Duration
    for p in pubs.values():
        p.wait_for_all_acked(Duration(seconds=10))
    print(json.dumps({"counts": dict(counts), "wall": wall}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


# --- tests ------------------------------------------------------------------------------------------------

def _recorder(env, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "adaptive_pendulum.nodes.mcap_recorder", "--ros-args", "-p", f"output:={out}",
                             *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _publisher(env, n: int, rate: float = 0.0) -> subprocess.Popen:
    env = {**env, "PYTHONPATH": str(HERE.parents[1])}  # this checkout's package, also where an older one is installed
    return subprocess.Popen([PY, str(HERE), str(n), str(rate)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _published(pub: subprocess.Popen, timeout: float = 120) -> dict:
    out, err = pub.communicate(timeout=timeout)
    assert pub.returncode == 0, err
    counts = json.loads(out.strip().splitlines()[-1])["counts"]
    return {("/clock" if k == "clock" else "/" + k): v for k, v in counts.items()}


def _stop(rec: subprocess.Popen, sig=signal.SIGINT, timeout: float = 30) -> tuple[str, str]:
    rec.send_signal(sig)
    out, err = rec.communicate(timeout=timeout)
    return out, err


def _wait_ready(rec: subprocess.Popen, out: Path) -> None:
    deadline = time.monotonic() + 20
    while not list(out.glob("*.mcap")):
        assert rec.poll() is None, rec.stderr.read()
        assert time.monotonic() < deadline, "recorder did not start"
        time.sleep(0.05)


def _wait_growing(out: Path, size: int = 200_000, timeout: float = 60) -> None:
    """Until the recorder has written `size` bytes of chunks (the publisher is under way)."""
    deadline = time.monotonic() + timeout
    while sum(f.stat().st_size for f in out.glob("*.mcap")) < size:
        assert time.monotonic() < deadline, "no data reached the bag"
        time.sleep(0.1)


def _rosbags_counts(path: Path) -> tuple[dict, dict]:
    """Every message deserialized by rosbags' own CDR reader (strict about sizes); (counts, types)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    counts = collections.Counter()
    with Reader(path) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for conn, _, raw in r.messages():
            ts.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
    return dict(counts), types


def test_round_trip_every_published_message_is_in_the_bag(ros_env, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from adaptive_pendulum.bag.reader import Bag
    from adaptive_pendulum.wire import codecs
    from adaptive_pendulum.wire import topics as T

    out = tmp_path / "bag"
    rec = _recorder(ros_env, out)
    _wait_ready(rec, out)
    published = _published(_publisher(ros_env, 3000))
    stdout, stderr = _stop(rec)
    assert rec.returncode == 0, stderr
    assert "wrote" in stdout
    bag = Bag(out)
    assert bag.contents.complete
    for topic, n in published.items():
        assert bag.topics[topic].count == n, topic
    # /parameter_events: the stand-in's declarations or the recorder's GetParameters snapshot
    params = bag.parameters()
    assert params["/pendulum_plant"]["dt"] == 1e-4
    assert params["/pendulum_plant"]["kp"] == [30.0, 30.0]
    changes = bag.parameter_changes()
    assert [(node, c) for _, node, c in changes] == [("/pendulum_plant", {"kp": [30.0, 30.0]})]
    assert 0 < changes[0][0] < 3000 * 100_000  # logged at the sample time it arrived in
    # log times are the sample times
    js = bag.topics["/joint_states"]
    assert sorted(js.log_ns.tolist()) == [k * 100_000 for k in range(3000)]
    desired = bag.topics["/" + T.DESIRED]
    (rows,) = codecs.decode_rows(codecs.Desired(1e-4), desired.sizes, desired.blob, desired.name)
    assert ("t",) + rows.labels == T.DESIRED_LABELS and rows.values.shape == (3000, 6)
    assert rows.k.tolist() == list(range(3000))
    # independent readers: rosbags (strict CDR) and mcap's own reader with the ros2 decoder
    counts, types = _rosbags_counts(out)
    assert {k: v for k, v in counts.items() if k in published} == published
    for name, typ in T.TYPES.items():
        if name not in (T.DIAGNOSTICS, T.PROGRESS):  # the stand-in publishes no reports; progress is not recorded
            assert types["/" + name] == typ
    assert types["/parameter_events"] == "rcl_interfaces/msg/ParameterEvent"
    with open(bag.file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels["/joint_states"].metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert channels["/joint_states"].metadata["topic_type_hash"].startswith("RIHS01_")
        assert "reliable" in channels["/joint_states"].metadata["offered_qos_profiles"]
        n = collections.Counter(ch.topic for _, ch, _, _ in reader.iter_decoded_messages())
        assert {k: v for k, v in n.items() if k in published} == published
        assert any(m.name == "rosbag2" for m in reader.iter_metadata())


def test_sigint_mid_run_leaves_a_complete_bag(ros_env, tmp_path):
    from adaptive_pendulum.bag.reader import Bag

    out = tmp_path / "bag"
    rec = _recorder(ros_env, out, "-p", "drain_max:=2.0")
    _wait_ready(rec, out)
    pub = _publisher(ros_env, 200000, rate=2000)
    _wait_growing(out)
    _, stderr = _stop(rec, signal.SIGINT)
    assert rec.returncode == 0, stderr
    pub.kill()
    pub.communicate()
    bag = Bag(out)
    assert bag.contents.complete
    n = bag.topics["/joint_states"].count
    assert 0 < n < 200000
    counts, _ = _rosbags_counts(out)  # metadata.yaml and the summary agree with the messages
    assert counts["/joint_states"] == n


def test_sigkill_mid_run_keeps_every_finished_chunk(ros_env, tmp_path):
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader
    from mcap.records import Message

    from adaptive_pendulum.bag import BagError
    from adaptive_pendulum.bag.reader import Bag

    out = tmp_path / "bag"
    rec = _recorder(ros_env, out, "-p", "chunk_size:=16384")
    _wait_ready(rec, out)
    pub = _publisher(ros_env, 200000, rate=2000)
    _wait_growing(out, 400_000)  # about 25 chunks of 16 KiB
    rec.send_signal(signal.SIGKILL)
    rec.communicate()
    pub.kill()
    pub.communicate()
    assert not (out / "metadata.yaml").exists()
    with pytest.raises(BagError, match="truncated"):
        Bag(out)
    bag = Bag(out, salvage=True)
    n = bag.topics["/joint_states"].count
    assert n >= 400 and bag.contents.chunks_read >= 20
    assert sorted(bag.topics["/joint_states"].log_ns.tolist()) == [k * 100_000 for k in range(n)]
    # mcap's own stream reader gets the same messages before it hits the cut
    seen = 0
    with open(next(out.glob("*.mcap")), "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                seen += isinstance(record, Message)
        except (McapError, EOFError, Exception):  # noqa: BLE001 - the cut ends the stream
            pass
    assert seen >= sum(t.count for t in bag.topics.values())


def test_recorder_refuses_to_overwrite_a_bag(ros_env, tmp_path):
    out = tmp_path / "bag"
    out.mkdir()
    (out / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    rec = _recorder(ros_env, out)
    _, err = rec.communicate(timeout=60)
    assert rec.returncode == 2
    assert err.strip().splitlines() == [f"mcap_recorder: error: cannot write the bag: bag output {out} already holds a "
                                        "bag (metadata.yaml)"]
    assert (out / "metadata.yaml").read_text().startswith("rosbag2_bagfile_information: {}")


if __name__ == "__main__":
    publish(int(sys.argv[1]), float(sys.argv[2]) if len(sys.argv) > 2 else 0.0)
