"""Start the graph's nodes as separate processes and watch their topics from the test process."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import numpy as np

NODES = ("trajectory_generator", "pd_controller", "feedforward_controller", "pendulum_plant")


def start_node(name: str, scenario_file, env: dict, params: dict | None = None, namespace: str = "") -> subprocess.Popen:
    cmd = [sys.executable, "-m", f"adaptive_pendulum.nodes.{name}", "--ros-args", "--params-file", str(scenario_file),
           "-p", "use_sim_time:=true"]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}", "-r", "/clock:=clock"]
    for k, v in (params or {}).items():
        cmd += ["-p", f"{k}:={json.dumps(v) if isinstance(v, (list, bool)) else v}"]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(procs, timeout: float = 10.0) -> dict[str, str]:
    """SIGINT every process still running; return each one's output."""
    out = {}
    for name, p in procs.items():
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

    def __init__(self, env: dict, dt: float, namespace: str = ""):
        import os

        os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from adaptive_pendulum.wire import qos

        DATA_QOS = qos.profile(qos.DATA)

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("test_watcher", namespace=namespace or "/", context=self.context)
        self.namespace = namespace
        self.dt = dt
        self.estimates: dict[int, tuple[str, np.ndarray]] = {}
        self.states: dict[int, np.ndarray] = {}
        # joint_states (what the plant waits for, wait_for_nodes) only once the estimates are matched to their
        # publisher: then no estimate of the run can go out before this watcher hears it
        self._est_sub = self.node.create_subscription(Float64MultiArray, "feedforward/estimates", self._on_est, DATA_QOS)
        self._state_sub = None
        self._make_state_sub = lambda: self.node.create_subscription(JointState, "joint_states", self._on_state, DATA_QOS)
        self.matched_after = None
        self._t0 = time.monotonic()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.failure = None
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            while not self._stop and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
                if self._state_sub is None and self._est_sub.get_publisher_count() >= 1:
                    self.matched_after = time.monotonic() - self._t0
                    self._state_sub = self._make_state_sub()
        except Exception as exc:  # noqa: BLE001 - reported by the tests
            self.failure = repr(exc)

    def _k(self, t: float) -> int:
        return int(round(t / self.dt))

    def _on_est(self, msg):
        self.estimates[self._k(msg.data[0])] = (msg.layout.dim[-1].label, np.array(msg.data[1:]))

    def _on_state(self, msg):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.states[self._k(t)] = np.array(list(msg.position) + list(msg.velocity))

    def wait_for(self, pred, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return True
            time.sleep(0.02)
        return pred()

    def set_parameters(self, node: str, values: dict, timeout: float = 10.0):
        """Call node's set_parameters service; returns the SetParametersResult list."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f"{node}/set_parameters")
        assert client.wait_for_service(timeout_sec=timeout), f"no {node}/set_parameters service"
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        fut = client.call_async(req)
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert fut.done(), f"{node}/set_parameters did not answer"
        return fut.result().results

    def close(self):
        self._stop = True
        self.thread.join(timeout=2)
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)
