"""Start the graph's nodes as separate processes, record them with the real recorder, and watch their topics from
the test process.

The watcher is an observer like any other (#19): the graph never waits for it, and when it falls behind it misses
samples. Whatever a test needs sample by sample comes from the recorder's bag (a member: the plant stays within a
window of its progress), read with rosbags; the watcher serves the live side (services, reports, progress)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import numpy as np
from adaptive_pendulum.nodes.qos import profile

NODES = ("trajectory_generator", "pd_controller", "feedforward_controller", "pendulum_plant")


def start_node(name: str, scenario_file, env: dict, params: dict | None = None,
               namespace: str = "") -> subprocess.Popen:
    cmd = [sys.executable, "-m", f"adaptive_pendulum.nodes.{name}", "--ros-args", "--params-file", str(scenario_file),
           "-p", "use_sim_time:=true"]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}", "-r", "/clock:=clock"]
    for k, v in (params or {}).items():
        cmd += ["-p", f"{k}:={json.dumps(v) if isinstance(v, (list, bool)) else v}"]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def start_recorder(bag, scenario_file, env: dict, namespace: str = "") -> subprocess.Popen:
    """The real mcap_recorder, writing `bag`: a member the plant waits for (wait_for_nodes: RECORDER)."""
    return start_node("mcap_recorder", scenario_file, env, {"output": str(bag)}, namespace)


RECORDER = {"wait_for_nodes": ["mcap_recorder"]}
# how long a parameter service call may take here: its latency is measured in test_observers (< 1 s); these tests
# check what a set does, on a 2-core machine that may be loaded by neighbours
SERVICE_WAIT_S = 30.0


def bag_samples(bag) -> tuple[dict, dict, list]:
    """From a bag, read with rosbags: estimates {k: (label, values)}, states {k: [th, dth]} and the reports."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from adaptive_pendulum.wire import status

    ts = get_typestore(Stores.ROS2_JAZZY)
    estimates, states, reports, dt = {}, {}, [], None
    with Reader(bag) as r:
        for conn, _, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic.endswith("/feedforward/estimates"):
                estimates[msg.data[0]] = (msg.layout.dim[-1].label, np.array(msg.data[1:]))
            elif conn.topic.endswith("/joint_states"):
                states[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = np.concatenate(
                    [msg.position, msg.velocity])
            elif conn.topic.endswith("/diagnostics"):
                reports += status.reports_of(msg)
    for rep in reports:
        if rep.kind == "run" and "dt" in rep.values:
            dt = float(rep.values["dt"])
    assert dt, "no run report with dt in the bag"
    est = {int(round(t / dt)): v for t, v in estimates.items()}
    st = {int(round(ns * 1e-9 / dt)): v for ns, v in states.items()}
    return est, st, reports


def stop(procs, timeout: float = 10.0) -> dict[str, str]:
    """SIGINT every process still running; return each one's output."""
    out = {}
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for name, p in procs.items():
        try:
            out[name] = p.communicate(timeout=timeout)[0]
        except subprocess.TimeoutExpired:
            p.kill()
            out[name] = p.communicate()[0]
    return out


class Watcher:
    """An rclpy node in the test process collecting feedforward/estimates and joint_states by sample."""

    def __init__(self, env: dict, dt: float, namespace: str = "", data: str = "estimates", ready: bool = True,
                 member: bool = False):
        """data: what to collect besides the reports: "estimates" (estimates and joint_states), "all" (also the
        efforts and accelerations), "none". It reads RELIABLE, KEEP_ALL like a member, but the graph does not wait
        for it: what it cannot keep up with, it misses (its dicts have gaps). ready: report `ready` once
        subscribed (a plant with test_watcher in wait_for_nodes then starts), or only when the test calls
        send_ready(). member: a member of the graph, as the recorder is (its ready report says `progress`, and it
        reports on recorder/progress the sample it holds everything through): a plant that waits for it
        (wait_for_nodes) stays within its window, so a test that needs every sample gets them on any machine."""
        import os

        os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from adaptive_pendulum.wire import qos

        DATA_QOS = profile(qos.MEMBER)

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("test_watcher", namespace=namespace or "/", context=self.context)
        self.namespace = namespace
        self.dt = dt
        self.estimates: dict[int, tuple[str, np.ndarray]] = {}
        self.states: dict[int, np.ndarray] = {}
        self.efforts: dict[str, dict[int, np.ndarray]] = {"pd/effort": {}, "feedforward/effort": {}}
        self.accelerations: dict[int, np.ndarray] = {}
        self.reports: list = []
        # joint_states (what the plant waits for, wait_for_nodes) only once the estimates are matched to their
        # publisher: then no estimate of the run can go out before this watcher hears it
        # raw messages read with the package's codecs (wire/): several times cheaper than rclpy's deserialisation,
        # so that this watcher keeps up with the graph on a busy machine
        from adaptive_pendulum.wire import cdr, codecs

        self._read_rows = cdr.multi_array_reader()
        self._states_codec, effort = codecs.JointStates(dt), codecs.Effort(dt)
        self._est_sub = self.node.create_subscription(Float64MultiArray, "feedforward/estimates", self._on_est,
                                                      DATA_QOS, raw=True) if data != "none" else None
        self._state_sub = None
        self._make_state_sub = lambda: self.node.create_subscription(JointState, "joint_states", self._on_state,
                                                                     DATA_QOS, raw=True)
        for topic, store in self.efforts.items():
            if data == "all":
                def on_effort(raw, store=store):
                    k, u = effort.decode(raw)
                    store[k] = np.array(u)
                self.node.create_subscription(JointState, topic, on_effort, DATA_QOS, raw=True)
            elif data != "none":  # a logger like the recorder subscribes to every topic a controller publishes
                self.node.create_subscription(JointState, topic, lambda raw: None, DATA_QOS, raw=True)
        if data != "none":  # and to the feedforward's monitors (core/monitors.py)
            for topic in ("feedforward/excitation", "feedforward/lyapunov"):
                self.node.create_subscription(Float64MultiArray, topic, lambda raw: None, DATA_QOS, raw=True)
        if data == "all":
            acc = codecs.accelerations(dt)

            def on_acc(raw):
                k, a = acc.decode(raw)
                self.accelerations[k] = np.array(a)
            self.node.create_subscription(Float64MultiArray, "joint_accelerations", on_acc, DATA_QOS, raw=True)
        from diagnostic_msgs.msg import DiagnosticArray

        from adaptive_pendulum.wire import status


        self.matched_after = None
        from diagnostic_msgs.msg import DiagnosticArray as _DA

        self._status_pub = self.node.create_publisher(_DA, "diagnostics", profile(qos.STATUS))
        self.member = member
        if member:
            from adaptive_pendulum.wire import topics

            self._progress = codecs.Progress("test_watcher")
            self._progress_pub = self.node.create_publisher(Float64MultiArray, topics.PROGRESS, profile(qos.DATA))
            self._progress_sent = -1
        self._ready_sent = not ready
        self._t0 = time.monotonic()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        # the parameter clients on a node and thread of their own: a reply never waits behind this watcher's data
        # backlog (it reads the per-sample topics in Python; on a busy machine it lags the graph by seconds)
        self.cnode = Node("test_watcher_params", namespace=namespace or "/", context=self.context,
                          start_parameter_services=False)
        self.cnode.create_subscription(DiagnosticArray, "diagnostics",  # the reports too: never behind the data
                                       lambda m: self.reports.extend(status.reports_of(m)), profile(qos.STATUS))
        self.cexecutor = SingleThreadedExecutor(context=self.context)
        self.cexecutor.add_node(self.cnode)
        self._stop = False
        self.failure = None
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        self.cthread = threading.Thread(target=self._spin_clients, daemon=True)
        self.cthread.start()

    def _spin(self):
        try:
            while not self._stop and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
                if self._state_sub is None and self._est_sub is not None and self._est_sub.get_publisher_count() >= 1:
                    self.matched_after = time.monotonic() - self._t0
                    self._state_sub = self._make_state_sub()
                if not self._ready_sent and self._state_sub is not None and self._state_sub.get_publisher_count() >= 1:
                    self._ready_sent = True  # as the graph's nodes do: the plant waits for it (wait_for_nodes)
                    self._send_ready()
                if self.member:
                    self._report_progress()
        except Exception as exc:  # noqa: BLE001 - reported by the tests
            self.failure = repr(exc)

    def _spin_clients(self):
        while not self._stop and self.context.ok():
            self.cexecutor.spin_once(timeout_sec=0.05)

    def _k(self, t: float) -> int:
        return int(round(t / self.dt))

    def _on_est(self, raw):
        labels, data = self._read_rows(raw)
        self.estimates[self._k(data[0])] = (",".join(labels), np.array(data[1:]))

    def _report_progress(self) -> None:
        """recorder/progress: the newest sample this watcher holds of every per-sample topic it reads."""
        held = [self.estimates, self.states] + ([*self.efforts.values(), self.accelerations]
                                                if self.efforts["pd/effort"] else [])
        if not all(held):
            return
        k = min(max(d) for d in held)
        if k > self._progress_sent:
            self._progress_sent = k
            self._progress_pub.publish(self._raw_progress(k))

    def _raw_progress(self, k: int):
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import Float64MultiArray

        return deserialize_message(self._progress.encode(int(round(k * self.dt * 1e9))), Float64MultiArray)

    def send_ready(self) -> None:
        self._ready_sent = True
        self._send_ready()

    def _send_ready(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

        from diagnostic_msgs.msg import KeyValue

        ns = self.namespace.rstrip("/") if self.namespace else ""
        values = [KeyValue(key="progress", value="true")] if self.member else []
        self._status_pub.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"{ns}/test_watcher: ready",
                                                                          values=values)]))

    def _stamp_k(self, msg) -> int:
        return self._k(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    def _on_state(self, raw):
        k, x = self._states_codec.decode(raw)
        self.states[k] = x

    def wait_for(self, pred, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return True
            time.sleep(0.02)
        return pred()

    def set_parameters(self, node: str, values: dict, timeout: float = SERVICE_WAIT_S):
        """Call node's set_parameters service; returns the SetParametersResult list."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.cnode.create_client(SetParameters, f"{node}/set_parameters")
        assert client.wait_for_service(timeout_sec=timeout), f"no {node}/set_parameters service"
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        fut = client.call_async(req)
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert fut.done(), f"{node}/set_parameters did not answer"
        return fut.result().results

    # --- parameters through the node's services, with rclpy's own client (what `ros2 param` uses) ----------------
    def _wait(self, fut, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert fut.done(), f"{what} did not answer within {timeout} s"
        return fut.result()

    def client(self, node: str):
        from rclpy.parameter_client import AsyncParameterClient

        c = self._clients.get(node) if hasattr(self, "_clients") else None
        if c is None:
            self._clients = getattr(self, "_clients", {})
            c = self._clients[node] = AsyncParameterClient(self.cnode, node)
            assert c.wait_for_services(timeout_sec=60), f"no parameter services of {node}"
        return c

    def set_params(self, node: str, values: dict, timeout: float = SERVICE_WAIT_S):
        """SetParameters (as `ros2 param set`): one SetParametersResult per parameter."""
        from rclpy.parameter import Parameter

        fut = self.client(node).set_parameters([Parameter(k, value=v) for k, v in values.items()])
        return self._wait(fut, timeout, f"{node}/set_parameters").results

    def get_params(self, node: str, names: list[str], timeout: float = SERVICE_WAIT_S) -> dict:
        """GetParameters (as `ros2 param get`), as Python values (arrays as lists)."""
        from rclpy.parameter import parameter_value_to_python

        fut = self.client(node).get_parameters(names)
        res = self._wait(fut, timeout, f"{node}/get_parameters")
        out = {}
        for n, v in zip(names, res.values):
            value = parameter_value_to_python(v)
            out[n] = list(value) if not isinstance(value, (str, bool, int, float)) else value
        return out

    def load_params(self, node: str, path, timeout: float = SERVICE_WAIT_S):
        """`ros2 param load`: every parameter of the file in one SetParameters call."""
        fut = self.client(node).load_parameter_file(str(path))
        return self._wait(fut, timeout, f"{node} load_parameter_file").results

    def close(self):
        self._stop = True
        self.thread.join(timeout=2)
        self.cthread.join(timeout=2)
        self.cnode.destroy_node()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)
