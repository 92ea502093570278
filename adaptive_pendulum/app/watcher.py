"""The bring-up's own node: it reads the graph's reports and claims the namespace for this run (#19)."""

from __future__ import annotations

import os
import socket
import threading
import time

from ..graph import GRAPH, PENDULUM_PLANT, RUN_BRINGUP
from ..nodes.qos import profile
from ..wire import qos, status
from ..wire.topics import DIAGNOSTICS

WATCHER = RUN_BRINGUP  # the node reading the reports; the plant waits for it (wait_for_nodes)


def progress_line(r: status.Report) -> str | None:
    """The line `run` prints for one of the plant's run reports (progress, or its end), or None."""
    if r.kind != status.RUN or r.node != PENDULUM_PLANT:
        return None
    v = r.values
    if v.get("state") == status.RUNNING:
        return (f"[{PENDULUM_PLANT}] progress t = {v['t']:.3f}/{(v['samples'] - 1) * v['dt']:.3f} s, "
                f"{v['samples_per_s']:.0f} samples/s, real-time factor {v['real_time_factor']:.3f}")
    return f"[{PENDULUM_PLANT}] {r.message}"


class ReportWatcher:
    """An rclpy node in this process reading the graph's reports on diagnostics (TRANSIENT_LOCAL: none is missed).

    Only this run's reports count (their `run` id); another run's are counted by node and dropped. At once it
    claims the namespace (a `claim` report: run id, pid, host, start time), so that a second `run` there refuses to
    start, naming this one (#19)."""

    def __init__(self, namespace: str | None, run_id: str, ros_args: list[str] | None = None,
                 nodes: list[str] | None = None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions


        self.rclpy = rclpy
        self.context = rclpy.Context()
        # an explicit argument list: given None, rclpy would read this process's own command line (`-p NAME:=VALUE`
        # looks to rcl like a deprecated remap rule, and is applied as one)
        rclpy.init(args=[WATCHER, "--ros-args", *(ros_args or [])], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(WATCHER, namespace=namespace or "/", context=self.context,
                         enable_rosout=False, start_parameter_services=False)
        self.run_id = run_id
        self.nodes = set(nodes or GRAPH)  # the graph nodes this run starts (`run --nodes`: a part of the graph)
        self.started_ns = time.time_ns()
        self.reports: list[status.Report] = []
        self.new: list[status.Report] = []
        self.claims: dict[str, dict] = {}  # run id -> the claim of another run in this namespace
        self.foreign: dict[str, int] = {}  # node -> reports of other runs, dropped
        self.earlier_runs: set[str] = set()  # this graph's own earlier experiments (new_run): dropped, not counted
        self.lock = threading.Lock()
        self.sub = self.node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on, profile(qos.STATUS))
        self.pub = self.node.create_publisher(DiagnosticArray, DIAGNOSTICS, profile(qos.STATUS))
        self.ready_sent = False
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        self._publish(status.CLAIM, "claim", {"run": run_id, "pid": os.getpid(), "host": socket.gethostname(),
                                              "started_ns": self.started_ns, "nodes": sorted(self.nodes)})

    def _publish(self, kind: str, message: str, values: dict) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        r = status.Report(WATCHER, kind, status.OK, message, values)
        self.pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name=f"{self.node.get_fully_qualified_name()}: {kind}", message=message,
            values=[KeyValue(key=kv["key"], value=kv["value"]) for kv in r.key_values()])]))

    def _on(self, msg) -> None:
        got = status.reports_of(msg)
        with self.lock:
            for r in got:
                run = r.values.get("run")
                run = None if run is None else str(run)
                if r.kind == status.CLAIM and run != self.run_id:
                    self.claims[run] = r.values
                elif run in self.earlier_runs:
                    continue  # a latched report of this graph's own earlier experiment: not another run's
                elif run is not None and run != self.run_id:
                    self.foreign[r.node] = self.foreign.get(r.node, 0) + 1
                else:
                    self.reports.append(r)
                    self.new.append(r)

    def _partner(self, c: dict) -> bool:
        """Another part of this experiment (`run --nodes` on another host): a claim of other nodes than ours."""
        return "nodes" in c and not self.nodes & set(c["nodes"])

    def rival(self) -> dict | None:
        """The claim of an older run in this namespace (this one must give way), or None."""
        with self.lock:
            older = [c for run, c in self.claims.items() if run != self.run_id and not self._partner(c)
                     and (int(c.get("started_ns", 0)), run) < (self.started_ns, self.run_id)]
        return min(older, key=lambda c: int(c.get("started_ns", 0))) if older else None

    def plant_side(self) -> list[dict]:
        """The claims of the parts with the plant that this part (no plant of its own) may join."""
        with self.lock:
            return [c for c in self.claims.values() if self._partner(c) and PENDULUM_PLANT in c["nodes"]]

    def running_nodes(self) -> list[str]:
        """Graph nodes already up in this namespace (started by hand, or by a run that does not claim)."""
        ns = self.node.get_namespace().rstrip("/")
        return sorted(f"{ns}/{n}" for n, n_ns in self.node.get_node_names_and_namespaces()
                      if n_ns.rstrip("/") == ns and n in GRAPH)

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)
            if not self.ready_sent:
                self._ready()

    def _ready(self) -> None:
        """Ready (status.READY) once every report writer the graph shows, the plant's among them, is matched: the
        plant (wait_for_nodes) starts only then, so no report of even the shortest run is missed."""
        writers = self.node.get_publishers_info_by_topic(self.sub.topic_name)
        if any(i.node_name == PENDULUM_PLANT for i in writers) and self.sub.get_publisher_count() >= len(writers):
            self.ready_sent = True
            self._publish(status.READY, "ready", {"run": self.run_id})

    def take(self) -> list[status.Report]:
        with self.lock:
            new, self.new = self.new, []
        return new

    def final(self) -> dict | None:
        with self.lock:
            return next((r.values for r in reversed(self.reports) if r.kind == status.RUN
                         and r.values.get("state") in status.FINAL), None)

    def new_run(self, run_id: str) -> None:
        """The next experiment of a managed graph: only its reports count from now on."""
        with self.lock:
            self.earlier_runs.add(self.run_id)
            self.run_id, self.reports, self.new, self.foreign = run_id, [], [], {}
        self.ready_sent = False  # ready again, for the next experiment's plant (its reports carry the new id)

    def bag_closed(self) -> status.Report | None:
        with self.lock:
            return next((r for r in reversed(self.reports) if r.kind == status.BAG), None)

    def transition_error(self, node: str) -> str | None:
        """The reason of node's last failed lifecycle transition (its lifecycle report), if any."""
        with self.lock:
            r = next((r for r in reversed(self.reports) if r.kind == status.LIFECYCLE and r.node == node), None)
        return r.values.get("reason") if r is not None and r.level >= status.ERROR else None

    def refused(self) -> list[dict]:
        with self.lock:
            return [{"node": r.node, "t": round(r.stamp_ns * 1e-9, 9), "name": r.values.get("name"),
                     "reason": r.values.get("reason")} for r in self.reports if r.kind == status.PARAMETERS]

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=2)
        self.executor.shutdown(timeout_sec=0.1)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
