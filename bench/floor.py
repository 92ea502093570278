"""Middleware floor: bare rclpy nodes (no project code) with the graph's per-sample message pattern.

Five roles as in the graph (adaptive_pendulum/topics.py, QoS of nodes/common.py): a trajectory generator
publishing 1000-sample blocks of desired samples 8 blocks ahead of /clock (RELIABLE, TRANSIENT_LOCAL, off the
critical path); a plant that is the clock master (per sample rosgraph_msgs/Clock every 10 samples and JointState
`joint_states`; once both replies stamped k are in, Float64MultiArray `joint_accelerations` of sample k and at
once sample k+1); pd (replies JointState `pd/effort`); feedforward (also subscribed to the accelerations; replies
JointState `feedforward/effort`, then publishes Float64MultiArray `feedforward/estimates`); and a passive logger
with raw subscriptions on every topic. Critical path: plant -> {pd, ff} -> plant, two hops. Data topics are
RELIABLE, VOLATILE; writers KEEP_LAST 1000, readers KEEP_ALL (as the graph, #19).

    python bench/floor.py --layout separate --executor events --samples 20000
"""

from __future__ import annotations

import argparse
import array
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROLES = ("trajectory", "pd", "feedforward", "logger", "plant")  # plant last: it waits for the others
EXECUTORS = ("single", "events")
SPINS = ("once", "loop")  # spin_once(timeout) per callback, or spin_until_future_complete(never, timeout): the C++ loop
DT_NS = 100_000  # 0.1 ms
CLOCK_EVERY = 10
BLOCK = 1000  # desired samples per block
LOOKAHEAD = 8  # blocks published ahead of the clock
HERE = Path(__file__).resolve()


def qos_profiles():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    # as the graph (wire/qos.py, #19): readers KEEP_ALL, writers KEEP_LAST 1000 (no reader holds a writer back)
    stream = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL,
                        durability=DurabilityPolicy.VOLATILE, depth=1)
    latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, depth=4 * LOOKAHEAD + 4)
    return stream, latched


def writer_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.VOLATILE, depth=1000)


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _set_stamp(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def _multiarray(label: str, rows: int, cols: int):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    dims = [MultiArrayDimension(label="samples", size=rows, stride=rows * cols)] if rows > 1 else []
    msg.layout.dim = dims + [MultiArrayDimension(label=label, size=cols, stride=cols)]
    return msg


def make_nodes(role: str, samples: int, warmup: int, on_done):
    """The node(s) of one role (or of every role for role == 'all')."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    stream, latched = qos_profiles()
    names = ["joint1", "joint2"]

    class Trajectory(Node):
        def __init__(self):
            super().__init__("trajectory_generator")
            self.pub = self.create_publisher(Float64MultiArray, "desired", latched)
            self.create_subscription(Clock, "/clock", self.on_clock, stream)
            self.end = 0
            for _ in range(LOOKAHEAD):
                self.publish_block()

        def publish_block(self):
            msg = _multiarray("t,th1d,th2d,dth1d,dth2d,ddth1d,ddth2d", BLOCK, 7)
            msg.data = array.array("d", [float(self.end + i // 7) * 1e-4 if i % 7 == 0 else 0.5
                                         for i in range(BLOCK * 7)])
            self.pub.publish(msg)
            self.end += BLOCK

        def on_clock(self, msg):
            while _stamp_ns(msg.clock) // DT_NS + LOOKAHEAD * BLOCK > self.end:
                self.publish_block()

    class Replier(Node):
        def __init__(self, name, effort_topic, estimates: bool):
            super().__init__(name)
            self.pub = self.create_publisher(JointState, effort_topic, writer_qos())
            self.est = (self.create_publisher(Float64MultiArray, "feedforward/estimates", writer_qos()) if estimates
                        else None)
            self.create_subscription(JointState, "joint_states", self.on_state, stream)
            self.create_subscription(Float64MultiArray, "desired", self.on_desired, latched)
            if estimates:  # the feedforward node also reads the plant's accelerations (Craig's W (42))
                self.create_subscription(Float64MultiArray, "joint_accelerations", self.on_acceleration, stream)
            self.blocks = []
            self.acc = None

        def on_acceleration(self, msg):
            self.acc = msg.data

        def on_desired(self, msg):
            self.blocks = (self.blocks + [msg.data])[-3:]

        def on_state(self, msg):
            out = JointState()
            out.header.stamp = msg.header.stamp
            out.name = names
            p, v = msg.position, msg.velocity
            out.effort = [25.0 * p[0] + 10.0 * v[0], 25.0 * p[1] + 10.0 * v[1]]
            self.pub.publish(out)  # the reply first: the estimates are off the critical path
            if self.est is not None:
                e = _multiarray("t,I1,I2,b,k", 1, 5)
                e.data = [_stamp_ns(msg.header.stamp) * 1e-9, 1.0, 1.0, 0.8, 0.8]
                self.est.publish(e)

    class Logger(Node):
        TOPICS = {"desired": (Float64MultiArray, True), "joint_states": (JointState, False),
                  "joint_accelerations": (Float64MultiArray, False), "pd/effort": (JointState, False),
                  "feedforward/effort": (JointState, False), "feedforward/estimates": (Float64MultiArray, False),
                  "/clock": (Clock, False)}

        def __init__(self):
            super().__init__("recorder")
            self.counts = {t: 0 for t in self.TOPICS}
            self.bytes = 0
            for topic, (typ, is_latched) in self.TOPICS.items():
                self.create_subscription(typ, topic, self._counter(topic), latched if is_latched else stream, raw=True)

        def _counter(self, topic):
            def cb(data: bytes):
                self.counts[topic] += 1
                self.bytes += len(data)
            return cb

    class Plant(Node):
        def __init__(self):
            super().__init__("pendulum_plant")
            self.js = self.create_publisher(JointState, "joint_states", writer_qos())
            self.acc = self.create_publisher(Float64MultiArray, "joint_accelerations", writer_qos())
            self.clock = self.create_publisher(Clock, "/clock", writer_qos())
            self.subs = [self.create_subscription(JointState, t, self._reply(i), stream)
                         for i, t in enumerate(("pd/effort", "feedforward/effort"))]
            self.k = -1
            self.got = [False, False]
            self.t0 = self.t_start = self.t_end = None
            self.timer = self.create_timer(0.05, self.on_timer)
            self.started = time.perf_counter()

        def ready(self) -> bool:
            return (self.js.get_subscription_count() >= 3 and self.acc.get_subscription_count() >= 2
                    and self.clock.get_subscription_count() >= 2
                    and all(s.get_publisher_count() >= 1 for s in self.subs)
                    and self.count_subscribers("feedforward/estimates") >= 1
                    and self.count_publishers("desired") >= 1)

        def on_timer(self):
            if self.k < 0:
                if self.ready():
                    self.t0 = time.perf_counter()
                    self.k = 0
                    self.send()
                elif time.perf_counter() - self.started > 60:
                    on_done(self, error="discovery did not complete in 60 s")
            elif self.k == 0:
                self.send()  # sample 0 again until both replies are in (a late reader match loses nothing then)

        def send(self):
            k = self.k
            ns = k * DT_NS
            msg = JointState()
            _set_stamp(msg.header.stamp, ns)
            msg.name = names
            msg.position = [0.1, 0.2]
            msg.velocity = [0.3, 0.4]
            msg.effort = [0.0, 0.0]
            if k % CLOCK_EVERY == 0:
                c = Clock()
                _set_stamp(c.clock, ns)
                self.clock.publish(c)
            self.js.publish(msg)

        def send_acceleration(self):
            """Sample k's acceleration under its torque: known once both replies are in, sent before sample k+1."""
            a = _multiarray("t,ddth1,ddth2", 1, 3)
            a.data = [self.k * DT_NS * 1e-9, 0.5, 0.6]
            self.acc.publish(a)

        def _reply(self, i):
            def cb(msg):
                if _stamp_ns(msg.header.stamp) != self.k * DT_NS or self.k < 0:
                    return
                self.got[i] = True
                if self.got[0] and self.got[1]:
                    self.got = [False, False]
                    if self.k == 0:
                        self.timer.cancel()
                    if self.k == warmup:
                        self.t_start = time.perf_counter()
                    self.send_acceleration()
                    if self.k == warmup + samples:
                        self.t_end = time.perf_counter()
                        on_done(self)
                        return
                    self.k += 1
                    self.send()
            return cb

    make = {"trajectory": lambda: [Trajectory()], "plant": lambda: [Plant()], "logger": lambda: [Logger()],
            "pd": lambda: [Replier("pd_controller", "pd/effort", False)],
            "feedforward": lambda: [Replier("feedforward_controller", "feedforward/effort", True)]}
    if role == "all":
        return [n for r in ROLES for n in make[r]()]
    return make[role]()


def executor_of(kind: str):
    import rclpy.executors

    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return rclpy.executors.SingleThreadedExecutor()


def serve(role: str, executor: str, samples: int, warmup: int, result: str | None, spin: str = "once") -> int:
    """Run one role (or 'all' in this process) until the plant is done or SIGINT; write the result JSON."""
    import rclpy
    import rclpy.task
    from rclpy.executors import ExternalShutdownException

    out: dict = {}

    def on_done(plant, error=None):
        out["done"] = True
        if error:
            out["error"] = error
        else:
            out.update(samples=samples, seconds=plant.t_end - plant.t_start,
                       samples_per_s=samples / (plant.t_end - plant.t_start), discovery_s=plant.t0 - plant.started)

    rclpy.init()
    try:
        nodes = make_nodes(role, samples, warmup, on_done)
        ex = executor_of(executor)
        for n in nodes:
            ex.add_node(n)
        never = rclpy.task.Future()
        try:
            while not out.get("done"):
                if spin == "loop":
                    ex.spin_until_future_complete(never, timeout_sec=0.05)
                else:
                    ex.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        logger = next((n for n in nodes if n.get_name() == "recorder"), None)
        if logger is not None:
            out["logger_counts"] = dict(logger.counts)
            out["logger_bytes"] = logger.bytes
        t = os.times()
        out["cpu_s"] = t.user + t.system
        if result:
            Path(result).write_text(json.dumps(out))
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
    finally:
        if rclpy.ok():
            rclpy.shutdown()
    return 0 if "error" not in out else 1


def ros_env(domain: int) -> dict:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def measure(layout: str, executor: str, samples: int, domain: int, warmup: int = 1000, timeout: float = 300.0,
            spin: str = "once") -> dict:
    """One floor run: 'separate' (one process per role) or 'one' (every node in one process, one executor)."""
    import psutil

    env = ros_env(domain)
    with tempfile.TemporaryDirectory(prefix="floor_") as tmp:
        roles = ROLES if layout == "separate" else ("all",)
        procs = {}
        for role in roles:
            cmd = [sys.executable, str(HERE), "--serve", role, "--executor", executor, "--samples", str(samples),
                   "--warmup", str(warmup), "--result", f"{tmp}/{role}.json", "--spin", spin]
            procs[role] = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        master = procs["plant" if layout == "separate" else "all"]
        ps = {r: psutil.Process(p.pid) for r, p in procs.items()}
        peak = {r: 0 for r in procs}
        deadline = time.monotonic() + timeout
        try:
            while master.poll() is None and time.monotonic() < deadline:
                for r, q in ps.items():
                    try:
                        peak[r] = max(peak[r], q.memory_info().rss)
                    except psutil.Error:
                        pass
                time.sleep(0.2)
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for p in procs.values():
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        res = {r: json.loads(Path(f"{tmp}/{r}.json").read_text()) if Path(f"{tmp}/{r}.json").exists() else {}
               for r in procs}
        errs = {r: p.stderr.read()[-500:] for r, p in procs.items()}
    top = res.get("plant" if layout == "separate" else "all", {})
    if "samples_per_s" not in top:
        raise RuntimeError(f"floor {layout}/{executor}: no result ({top.get('error') or errs})")
    logger = res.get("logger" if layout == "separate" else "all", {})
    return {"layout": layout, "executor": executor, "spin": spin, "samples": samples,
            "samples_per_s": top["samples_per_s"], "seconds": top["seconds"], "discovery_s": top["discovery_s"],
            "cpu_s": {r: v.get("cpu_s") for r, v in res.items()},
            "peak_rss_mb": {r: v / 2**20 for r, v in peak.items()},
            "logger_counts": logger.get("logger_counts")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--serve", choices=ROLES + ("all",), help=argparse.SUPPRESS)
    p.add_argument("--result", help=argparse.SUPPRESS)
    p.add_argument("--layout", choices=("separate", "one"), default="separate")
    p.add_argument("--executor", choices=EXECUTORS, default="events")
    p.add_argument("--samples", type=int, default=20000)
    p.add_argument("--warmup", type=int, default=1000)
    p.add_argument("--spin", choices=SPINS, default="once")
    p.add_argument("--domain", type=int, default=160)
    a = p.parse_args(argv)
    if a.serve:
        return serve(a.serve, a.executor, a.samples, a.warmup, a.result, a.spin)
    print(json.dumps(measure(a.layout, a.executor, a.samples, a.domain, a.warmup, spin=a.spin), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
