"""Issue 19, "services never wait on data": how long a node's parameter service takes to answer while one of its
subscriptions is flooded faster than its callback keeps up (1 ms per message, a message every 0.2 ms), three ways
side by side: rclpy's EventsExecutor alone, the EventsExecutor with the nodes' spin loop answering services between
spins (nodes/process.py answer_services, what the graph's nodes do), and the SingleThreadedExecutor.

    .venv/bin/python bench/services.py [--seconds 20] [--domain 175]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def role(name: str, seconds: float) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    if name == "flood":
        n = Node("flood")
        p = n.create_publisher(Float64MultiArray, "flood", QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                                                                        reliability=ReliabilityPolicy.RELIABLE))
        msg, end = Float64MultiArray(data=[1.0] * 8), time.time() + seconds
        while time.time() < end:
            p.publish(msg)
            time.sleep(0.0002)
        return 0
    from adaptive_pendulum.nodes.process import SERVICE_EVERY_S, answer_services

    n = Node("victim")
    keep_all = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    n.create_subscription(Float64MultiArray, "flood", lambda m: time.sleep(0.001), keep_all)
    if name == "single":
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor()
    else:
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    ex.add_node(n)
    end, last = time.time() + seconds, 0.0
    while time.time() < end:
        ex.spin_once(timeout_sec=0.05)
        if name == "pump" and time.monotonic() - last >= SERVICE_EVERY_S:
            last = time.monotonic()
            answer_services([n])
    return 0


def ask(count: int) -> list[float | None]:
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.node import Node

    rclpy.init()
    n = Node("asker")
    c = n.create_client(GetParameters, "/victim/get_parameters")
    c.wait_for_service(10)
    out = []
    for _ in range(count):
        t = time.perf_counter()
        f = c.call_async(GetParameters.Request(names=["use_sim_time"]))
        rclpy.spin_until_future_complete(n, f, timeout_sec=10)
        out.append(time.perf_counter() - t if f.done() else None)
        if not f.done():
            c.remove_pending_request(f)
        time.sleep(0.3)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--domain", type=int, default=175)
    ap.add_argument("--role")
    a = ap.parse_args()
    if a.role:
        return role(a.role, a.seconds)
    env = {**os.environ, "ROS_DOMAIN_ID": str(a.domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    os.environ.update(env)
    rows = []
    for mode in ("events", "pump", "single"):
        me = [sys.executable, __file__, "--seconds", str(a.seconds + 8)]
        victim = subprocess.Popen(me + ["--role", mode], env=env)
        time.sleep(3)
        flood = subprocess.Popen(me + ["--role", "flood"], env=env)
        time.sleep(2)
        got = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
                              f"import services; print(services.ask({int(a.seconds / 1.3)}))"],
                             env=env, capture_output=True, text=True).stdout.strip().splitlines()[-1]
        for p in (flood, victim):
            p.kill()
            p.wait()
        lat = eval(got)  # noqa: S307 - our own child's list of floats and Nones
        answered = [x for x in lat if x is not None]
        rows.append((mode, len(answered), len(lat), max(answered) if answered else float("nan")))
    print("get_parameters while a subscription is flooded (answered / asked, worst latency):")
    for mode, ok, n, worst in rows:
        label = {"events": "EventsExecutor alone", "pump": "EventsExecutor + answer_services (the graph's nodes)",
                 "single": "SingleThreadedExecutor"}[mode]
        print(f"  {label:54s} {ok:3d} / {n:3d}   worst {worst:7.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
