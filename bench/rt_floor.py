"""Realtime floor: bare rclpy (no project code), the realtime graph's critical path at a fixed rate.

A plant process ticks on absolute wall-clock deadlines (planned_k = t0 + k dt, as nodes/timing.py and the plant's
`sync realtime` do), publishes JointState `joint_states` stamped k at tick k, and counts for each of two repliers
(`pd/effort`, `feedforward/effort`, each a process answering every state with a JointState of the same stamp)
the reply to sample k as late when it arrives after tick k+1 (the tick it is meant for) or never. Loop latency
is publish -> reply arrival (wall time), release jitter actual minus planned tick time. RELIABLE, KEEP_ALL,
VOLATILE (the graph's data QoS); EventsExecutor spun with `spin_until_future_complete(never, timeout)` up to the
next deadline, as the nodes spin. No recorder, no computation.

    python bench/rt_floor.py --rate 1000 --seconds 60        # prints one JSON line
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time

REPLIERS = ("pd/effort", "feedforward/effort")


def qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, depth=1000)


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def replier(topic: str) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node(topic.split("/")[0] + "_floor")
    pub = node.create_publisher(JointState, topic, qos())
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))

    def on_state(msg):
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.effort = [0.1, 0.2]
        pub.publish(out)

    node.create_subscription(JointState, "joint_states", on_state, qos())
    ex = EventsExecutor()
    ex.add_node(node)
    never = Future()
    while not stop:
        ex.spin_until_future_complete(never, timeout_sec=0.05)
    print(json.dumps({"role": topic, "cpu_s": cpu_s()}), flush=True)


def plant(rate: float, seconds: float) -> dict:
    import numpy as np
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("plant_floor")
    dt = 1.0 / rate
    n = int(round(seconds * rate))
    pub = node.create_publisher(JointState, "joint_states", qos())
    sent = np.full(n + 2, np.nan)
    arrived = np.full((len(REPLIERS), n + 2), np.nan)
    ticks = np.full(n + 2, np.nan)  # actual time of tick k

    def on_reply(i, msg):
        k = msg.header.stamp.sec * 1_000_000 + msg.header.stamp.nanosec // 1000
        if 0 <= k < arrived.shape[1]:
            arrived[i, k] = time.perf_counter()

    subs = [node.create_subscription(JointState, t, lambda m, i=i: on_reply(i, m), qos())
            for i, t in enumerate(REPLIERS)]
    ex = EventsExecutor()
    ex.add_node(node)
    never = Future()
    t_wait = time.monotonic() + 60
    while any(s.get_publisher_count() < 1 for s in subs) or pub.get_subscription_count() < len(REPLIERS):
        ex.spin_until_future_complete(never, timeout_sec=0.05)
        if time.monotonic() > t_wait:
            raise SystemExit("rt_floor: the repliers did not connect within 60 s")
    time.sleep(0.5)
    msg = JointState()
    msg.position = [0.0, 0.0]
    msg.velocity = [0.0, 0.0]
    msg.effort = [0.0, 0.0]
    cpu0 = cpu_s()
    t0 = time.perf_counter() + 0.1
    k = 0
    while k <= n:
        planned = t0 + k * dt
        now = time.perf_counter()
        if now >= planned:
            ticks[k] = now
            us = k  # the stamp carries k (microseconds field as the index: no float round trip)
            msg.header.stamp = Time(sec=us // 1_000_000, nanosec=(us % 1_000_000) * 1000)
            sent[k] = time.perf_counter()
            pub.publish(msg)
            k += 1
            continue
        ex.spin_until_future_complete(never, timeout_sec=min(0.05, planned - now))
    end = time.perf_counter() + 0.5
    while time.perf_counter() < end:
        ex.spin_until_future_complete(never, timeout_sec=0.05)
    cpu = cpu_s() - cpu0
    ks = np.arange(n)  # replies to samples 0..n-1, each meant for tick k+1
    late = np.isnan(arrived[:, ks]) | (arrived[:, ks] > ticks[ks + 1])
    lat = (arrived[:, ks] - sent[ks]).ravel()
    lat = lat[~np.isnan(lat)]
    jit = ticks[: n + 1] - (t0 + np.arange(n + 1) * dt)
    return {"role": "plant", "rate_hz": rate, "ticks": n, "late_fraction": float(late.mean()),
            "late": {t: int(late[i].sum()) for i, t in enumerate(REPLIERS)},
            "latency_s": {"p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
                          "max": float(lat.max())},
            "jitter_s": {"p99": float(np.percentile(jit, 99)), "max": float(jit.max())}, "cpu_s": cpu}


def run(rate: float, seconds: float, env: dict | None = None) -> dict:
    """The three processes; returns the plant's figures with each process's CPU seconds."""
    env = {**os.environ, **(env or {})}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    me = [sys.executable, os.path.abspath(__file__)]
    reps = [subprocess.Popen([*me, "--serve", t], env=env, stdout=subprocess.PIPE, text=True) for t in REPLIERS]
    try:
        p = subprocess.run([*me, "--serve", "plant", "--rate", str(rate), "--seconds", str(seconds)], env=env,
                           capture_output=True, text=True, timeout=seconds + 120)
        if p.returncode != 0:
            raise RuntimeError(f"rt_floor plant failed: {p.stderr.strip()[-500:]}")
        out = json.loads(p.stdout.strip().splitlines()[-1])
    finally:
        for r in reps:
            r.send_signal(signal.SIGTERM)
    out["cpu_s_per_process"] = {"plant": out.pop("cpu_s")}
    for t, r in zip(REPLIERS, reps):
        try:
            line = r.communicate(timeout=10)[0].strip().splitlines()[-1]
            out["cpu_s_per_process"][t] = json.loads(line)["cpu_s"]
        except (subprocess.TimeoutExpired, IndexError, ValueError):
            r.kill()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--serve", choices=("plant", *REPLIERS))
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    if a.serve == "plant":
        print(json.dumps(plant(a.rate, a.seconds)), flush=True)
    elif a.serve:
        replier(a.serve)
    else:
        print(json.dumps(run(a.rate, a.seconds)))


if __name__ == "__main__":
    main()
