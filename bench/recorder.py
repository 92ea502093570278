"""Recorder throughput: how many messages/s the project's mcap_recorder node records with zero drops, and its memory.

A streamer process publishes the graph's per-sample message mix (JointState joint_states, pd/effort,
feedforward/effort; Float64MultiArray joint_accelerations, feedforward/estimates; Clock every 10 samples; a
1000-sample desired block every 1000 samples) with the graph's QoS, either as fast as it can or paced at a
sample rate. The recorder (`python -m adaptive_pendulum.nodes.mcap_recorder --ros-args -p output:=DIR -p
topics:=[...]`) records them; afterwards the bench counts the messages in DIR/*.mcap with the `mcap` library
and compares with what was published. The recorder's RSS is sampled throughout. Skips while the node is missing.
"""

from __future__ import annotations

import importlib.util
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from floor import BLOCK, CLOCK_EVERY, DT_NS, _multiarray, _set_stamp, qos_profiles, ros_env

HERE = Path(__file__).resolve()
TOPICS = ["desired", "joint_states", "joint_accelerations", "pd/effort", "feedforward/effort", "feedforward/estimates",
          "/clock"]


def available() -> str | None:
    if importlib.util.find_spec("adaptive_pendulum.nodes.mcap_recorder") is None:
        return "adaptive_pendulum/nodes/mcap_recorder.py does not exist yet"
    return None


def stream(samples: int, rate: float, result: str) -> int:
    """The streamer process: wait for the recorder on every topic, then publish `samples` samples' messages."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    stream_qos, latched = qos_profiles()
    rclpy.init()
    try:
        node = Node("bench_streamer")
        types = {"desired": Float64MultiArray, "joint_states": JointState, "joint_accelerations": Float64MultiArray,
                 "pd/effort": JointState, "feedforward/effort": JointState, "feedforward/estimates": Float64MultiArray,
                 "/clock": Clock}
        pubs = {t: node.create_publisher(typ, t, latched if t == "desired" else stream_qos) for t, typ in types.items()}
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() < 1 for p in pubs.values()):
            if time.monotonic() > deadline:
                raise SystemExit("bench_streamer: the recorder did not subscribe to every topic within 60 s")
            time.sleep(0.05)
        time.sleep(0.5)
        counts = dict.fromkeys(TOPICS, 0)
        names = ["joint1", "joint2"]
        Path(result + ".started").touch()
        t0 = time.perf_counter()
        for k in range(samples):
            if rate > 0:
                lag = t0 + k / rate - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)
            ns = k * DT_NS
            if k % BLOCK == 0:
                d = _multiarray("t,th1d,th2d,dth1d,dth2d,ddth1d,ddth2d", BLOCK, 7)
                d.data = [0.5] * (BLOCK * 7)
                pubs["desired"].publish(d)
                counts["desired"] += 1
            if k % CLOCK_EVERY == 0:
                c = Clock()
                _set_stamp(c.clock, ns)
                pubs["/clock"].publish(c)
                counts["/clock"] += 1
            js = JointState()
            _set_stamp(js.header.stamp, ns)
            js.name, js.position, js.velocity, js.effort = names, [0.1, 0.2], [0.3, 0.4], [0.5, 0.6]
            pubs["joint_states"].publish(js)
            for topic in ("pd/effort", "feedforward/effort"):
                e = JointState()
                _set_stamp(e.header.stamp, ns)
                e.name, e.effort = names, [1.0, 2.0]
                pubs[topic].publish(e)
            a = _multiarray("t,ddth1,ddth2", 1, 3)
            a.data = [ns * 1e-9, 0.5, 0.6]
            pubs["joint_accelerations"].publish(a)
            est = _multiarray("t,I1,I2,b,k", 1, 5)
            est.data = [ns * 1e-9, 1.0, 1.0, 0.8, 0.8]
            pubs["feedforward/estimates"].publish(est)
            counts["joint_states"] += 1
            counts["pd/effort"] += 1
            counts["feedforward/effort"] += 1
            counts["joint_accelerations"] += 1
            counts["feedforward/estimates"] += 1
        seconds = time.perf_counter() - t0
        # reliable writers still hold what the recorder has not acknowledged: wait for it before exiting
        acked = all(p.wait_for_all_acked(Duration(seconds=60)) for p in pubs.values())
        drain = time.perf_counter() - t0 - seconds
        Path(result).write_text(json.dumps({"published": counts, "seconds": seconds, "all_acked": acked,
                                            "drain_s": drain}))
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


def count_bag(directory: Path) -> dict[str, int]:
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    for f in sorted(directory.rglob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None:
                for cid, n in summary.statistics.channel_message_counts.items():
                    topic = summary.channels[cid].topic
                    counts[topic] = counts.get(topic, 0) + n
            else:  # no summary (recorder killed): count by reading
                for _, channel, _ in reader.iter_messages():
                    counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def _norm(topic: str) -> str:
    return topic.lstrip("/")


def measure(samples: int, rate: float, domain: int) -> dict:
    """One recorder run at `rate` samples/s (0: as fast as the streamer can)."""
    import psutil

    env = ros_env(domain)
    with tempfile.TemporaryDirectory(prefix="recbench_") as tmp:
        out_dir = Path(tmp) / "bag"
        topics = json.dumps(TOPICS)
        rec = subprocess.Popen([sys.executable, "-m", "adaptive_pendulum.nodes.mcap_recorder", "--ros-args",
                                "-p", f"output:={out_dir}", "-p", f"topics:={topics}"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        streamer = subprocess.Popen([sys.executable, str(HERE), "--stream", str(samples), str(rate),
                                     f"{tmp}/stream.json"],
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        ps = psutil.Process(rec.pid)
        rss = []  # (seconds since the stream began, MB) while streaming
        idle = None
        t0 = None
        started = Path(f"{tmp}/stream.json.started")
        try:
            while streamer.poll() is None:
                try:
                    mb = ps.memory_info().rss / 2**20
                    if t0 is None and started.exists():
                        t0 = time.monotonic()
                        idle = mb
                    if t0 is not None:
                        rss.append((time.monotonic() - t0, mb))
                except psutil.Error:
                    pass
                if rec.poll() is not None:
                    streamer.kill()
                    break
                time.sleep(0.25)
            time.sleep(1.0)
            cpu = sum(ps.cpu_times()[:2]) if rec.poll() is None else None
        finally:
            if rec.poll() is None:
                rec.send_signal(signal.SIGINT)
            try:
                rec.wait(60)
            except subprocess.TimeoutExpired:
                rec.kill()
                rec.wait()
            if streamer.poll() is None:
                streamer.kill()
        log = rec.stdout.read()
        sfile = Path(f"{tmp}/stream.json")
        if not sfile.exists():
            raise RuntimeError(f"recorder bench: streamer gave no result: {streamer.stdout.read()[-400:]} "
                               f"/ recorder: {log[-400:]}")
        st = json.loads(sfile.read_text())
        recorded = {_norm(k): v for k, v in count_bag(out_dir).items()}
        bag_mb = sum(f.stat().st_size for f in out_dir.rglob("*") if f.is_file()) / 2**20 if out_dir.exists() else 0.0
    published = {_norm(k): v for k, v in st["published"].items()}
    total = sum(published.values())
    drops = {t: published[t] - recorded.get(t, 0) for t in published if published[t] != recorded.get(t, 0)}
    mem = [m for _, m in rss]
    at = {f"{q}%": mem[min(len(mem) - 1, len(mem) * q // 100)] for q in (25, 50, 75, 100)} if mem else {}
    late = rss[len(rss) // 2:]
    slope = None
    if len(late) >= 4 and late[-1][0] > late[0][0]:
        import numpy as np
        slope = float(np.polyfit([t for t, _ in late], [m for _, m in late], 1)[0]) * 60.0
    return {"rate_samples_per_s": rate or None, "samples": samples, "messages": total, "seconds": st["seconds"],
            "messages_per_s": total / st["seconds"], "samples_per_s": samples / st["seconds"],
            "all_acked": st.get("all_acked"), "ack_wait_s": st.get("drain_s"),
            "recorded": sum(recorded.values()), "drops": drops, "zero_drops": not drops,
            "recorder_exit": rec.returncode, "recorder_cpu_s": cpu, "bag_mb": bag_mb,
            "rss_mb": {"idle": idle, **at, "peak": max(mem) if mem else None,
                       "growth_mb_per_min_second_half": slope},
            "recorder_log_tail": log.strip().splitlines()[-3:]}


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--stream":
        sys.exit(stream(int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]))
    print(json.dumps(measure(int(sys.argv[1]) if len(sys.argv) > 1 else 20000,
                             float(sys.argv[2]) if len(sys.argv) > 2 else 0.0,
                             int(sys.argv[3]) if len(sys.argv) > 3 else 164), indent=2))
