"""Parameters from the core's table (core/parameters.py) as a node declares and validates them.

Every parameter gets a ParameterDescriptor (description, range, read-only); every set, from `ros2 param set`,
`ros2 param load` or a client, is checked by the table's own check (the same as for a parameter file) and
refused with a reason naming the parameter and the bound. A refusal is also reported on `diagnostics`.
"""

from __future__ import annotations

import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode
from rclpy.parameter import Parameter

from ..core.errors import BadInput
from ..core.params.table import Spec, dependent_specs, specs_for
from ..core.params.views import view
from ..graph import GRAPH
from ..wire import qos, status
from ..wire.topics import DIAGNOSTICS
from .managed import ACTIVE, FINALIZED, INACTIVE, UNCONFIGURED, Managed
from .qos import profile
from .realtime import realtime


SEND_LIMIT_S = 10.0
ACK_LIMIT_S = 10.0  # at the end, the longest a node waits for its readers to acknowledge what it published


class StartupError(BadInput):
    """A node cannot start (bad parameter, unusable output): one line, exit code 2."""


def descriptor(spec: Spec) -> ParameterDescriptor:
    """rclpy's read_only is for ever; a managed node's read-only parameters can be set again after cleanup (#25), so
    the node itself refuses them while configured (ParametrizedNode.refusal) and the constraints say so."""
    d = ParameterDescriptor(description=spec.description, read_only=False)
    notes = ["read-only while configured (cleanup first)"] if spec.read_only else []
    if spec.kind is float or spec.required:
        # accept `-p duration:=2` and integer arrays (check() and coerce() make them doubles), and a parameter
        # without default that stays unset (check() says it is needed)
        d.dynamic_typing = True
    if spec.kind is float:
        if not spec.is_array and (spec.low is not None or spec.high is not None):
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.low if spec.low is not None else -1e300),
                                                         to_value=float(spec.high if spec.high is not None else 1e300))]
    if spec.kind is int and not spec.is_array and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low),
                                        to_value=int(spec.high if spec.high is not None else 2**62))]
    if spec.is_array and spec.low is not None:
        notes.append(f"every element >= {spec.low:g}" + (f" and <= {spec.high:g}" if spec.high is not None else ""))
    if spec.low_open:
        notes.append(f"> {spec.low:g}")
    if spec.length:
        notes.append(f"{spec.length} elements")
    if spec.choices:
        notes.append("one of: " + ", ".join(spec.choices))
    if spec.required:
        notes.append("required (no default)")
    d.additional_constraints = "; ".join(notes)
    return d


class ParametrizedNode(Managed, LifecycleNode):
    """A managed node (nodes/managed.py) whose parameters are declared from the core's table and validated at
    configure and on every set; it reports on `diagnostics`. Subclasses set `node_key`, their name in the table
    (graph.py), and implement setup() (and teardown(), start(), pause() where they need them)."""

    node_key: str = ""

    def __init__(self, name: str | None = None, **kwargs):
        super().__init__(name or self.node_key, **kwargs)
        self._specs: dict[str, Spec] = {}
        self._declare(specs_for(self.node_key))
        self._declare(dependent_specs(self.node_key, self.values()))  # e.g. each trajectory segment's parameters
        self.add_pre_set_parameters_callback(self._before_set)
        self.add_post_set_parameters_callback(self._after_set)
        self.add_on_set_parameters_callback(self._on_set)
        self.changed: set[str] = set()
        self.rejected: list[dict] = []
        self.error: str | None = None
        self.exit_code = 0
        self.status_pub = self.create_publisher(status_message_type(), DIAGNOSTICS, profile(qos.STATUS))
        self.report_stamp_ns = 0  # the simulated time reports are stamped with (the node's latest sample)
        self.run_id = self.param("run_id") if "run_id" in self._specs else ""  # every report carries it (configure)
        self.earlier_runs: set[str] = set()  # this node's own earlier experiments (a managed graph, #25)
        self.flush_until: float | None = None
        self.follow = None  # nodes/follow.py EndWithPlant, for the nodes that end with their run

    # --- parameters ------------------------------------------------------------------------------------------
    def _declare(self, specs) -> None:
        """Declare `specs` (those not declared yet) with their descriptors; their values are checked at configure."""
        for spec in specs:
            if spec.name not in self._specs:
                self._specs[spec.name] = spec
                self.declare_parameter(spec.name, spec.default, descriptor(spec))

    def _after_set(self, params) -> None:
        """A new trajectory.types declares its segments' parameters (a managed node between two experiments)."""
        if any(p.name == "trajectory.types" for p in params):
            self._declare(dependent_specs(self.node_key, self.values()))

    def _configure(self) -> None:
        """configure: every value checked (a bad one refuses the transition in one line), then the node's setup."""
        run_id = self.param("run_id") if "run_id" in self._specs else ""
        if self.run_id and run_id != self.run_id:
            self.earlier_runs.add(self.run_id)
        self.run_id = run_id
        self._declare(dependent_specs(self.node_key, self.values()))
        for spec in self._specs.values():
            reason = spec.check(spec.coerce(self.get_parameter(spec.name).value))
            if reason:
                raise StartupError(f"bad parameter: {reason}")
        self.changed.clear()
        super()._configure()
        realtime([self])  # sync realtime: this process's threads at SCHED_FIFO (once)
        if self.node_key in GRAPH:  # the setup, latched (/parameter_events is not: wire/status.py DECLARED)
            self.report(status.DECLARED, status.OK, "parameters at configure", self.values(), 0)

    def param(self, name: str):
        return self._specs[name].coerce(self.get_parameter(name).value)

    def values(self) -> dict:
        """Every parameter of this node from the table, in its declared type."""
        return {name: self.param(name) for name in self._specs}

    def typed(self):
        """This node's parameters as a typed, frozen view (core/params/views.py): `p.dt`, `p.pendulum_length`."""
        return view(self.node_key, self.values())

    def refusal(self, p) -> str | None:
        """Why a set of `p` is refused (read-only, or the table's check), or None."""
        spec = self._specs.get(p.name)
        if spec is None:
            return None  # use_sim_time and other ROS parameters: rclpy's own checks
        if spec.read_only and self.lc != UNCONFIGURED:
            return f"{p.name} is read-only while {self.get_name()} is configured (set it at start-up, or cleanup first)"
        if p.type_ == Parameter.Type.NOT_SET:  # `ros2 param delete`: rclpy's own reason for a static parameter
            return "Static parameter cannot be undeclared"
        return spec.check(spec.coerce(p.value))

    def _before_set(self, params):
        """Runs before rclpy's own checks (read-only, ranges): a double (or double array) given as integers (as people
        type `[30, 30]`) becomes doubles, so the declared type never drifts; every refusal is recorded, whoever
        refuses it."""
        params = [self._as_declared(p) for p in params]
        for p in params:
            reason = self.refusal(p)
            if reason:
                self.rejected.append({"name": p.name, "reason": reason})
                self.report(status.PARAMETERS, status.WARN, f"refused {p.name}: {reason}",
                            {"name": p.name, "reason": reason, "refused": len(self.rejected)})
                self.get_logger().warning(f"refused a set of {p.name}: {reason}")
        return params

    def _as_declared(self, p):
        spec = self._specs.get(p.name)
        if spec is None or spec.kind is not float:
            return p
        if p.type_ == Parameter.Type.INTEGER:
            return Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        if p.type_ == Parameter.Type.INTEGER_ARRAY:
            return Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
        return p

    def _on_set(self, params) -> SetParametersResult:
        values = {}
        for p in params:
            reason = self.refusal(p)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            if p.name in self._specs:
                values[p.name] = self._specs[p.name].coerce(p.value)
        self.changed.update(values)  # applied at the next sample
        for name, value in values.items():
            self.get_logger().debug(f"set {name} = {value!r} (applied at the next sample)")
        return SetParametersResult(successful=True)

    # --- publishing --------------------------------------------------------------------------------------------
    def send(self, pub, data) -> None:
        """Publish. The graph's writers are KEEP_LAST (wire/qos.py): no reader holds them back. Should the middleware
        still refuse a sample (a KEEP_ALL writer of a user's own profile whose history is full: Fast DDS gives up
        after its blocking time, 100 ms), retry and say which readers the topic has; give up (and fail, naming
        them) after SEND_LIMIT_S."""
        try:
            pub.publish(data)
        except RCLError:
            self._send_waiting(pub, data)

    def readers_of(self, topic: str) -> str:
        """The nodes reading `topic`, by name (who may be holding a writer back)."""
        names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                        for i in self.get_subscriptions_info_by_topic(topic)})
        return ", ".join(names) or "none"

    def _send_waiting(self, pub, data) -> None:
        t0 = time.monotonic()
        self.get_logger().warning(f"publishing on {pub.topic_name} waits for a reader that does not keep up "
                                  f"(readers: {self.readers_of(pub.topic_name)})")
        while True:
            try:
                pub.publish(data)
                return
            except RCLError as exc:
                if time.monotonic() - t0 > SEND_LIMIT_S:
                    raise RuntimeError(f"publishing on {pub.topic_name}: no reader took the sample for "
                                       f"{SEND_LIMIT_S:g} s (readers: {self.readers_of(pub.topic_name)}; "
                                       f"{str(exc).split(', at /')[0]})") from None

    # --- reports ---------------------------------------------------------------------------------------------
    def report(self, kind: str, level: int, message: str, values: dict, stamp_ns: int | None = None) -> None:
        """Publish one report on diagnostics, stamped with simulated time (default: the node's latest sample)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        ns = self.report_stamp_ns if stamp_ns is None else stamp_ns
        r = status.Report(self.get_name(), kind, level, message, {**values, "run": self.run_id} if self.run_id
                          else values)
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
        msg.status = [DiagnosticStatus(level=bytes([level]), name=f"{self.get_fully_qualified_name()}: {kind}",
                                       message=message, values=[KeyValue(key=kv["key"], value=kv["value"])
                                                                for kv in r.key_values()])]
        self.status_pub.publish(msg)
        self.get_logger().debug(f"reported {kind}: {message}")

    # --- guarded callbacks and the process lifecycle (lifecycle.py) -------------------------------------------
    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """Every callback guarded: an exception stops the node with one error line (EventsExecutor would crash)."""
        def guarded(msg, fn=callback):
            if self.error is not None:
                return
            try:
                fn(msg)
            except Exception as exc:  # noqa: BLE001 - reported, then the node stops with exit code 1
                self.fail(f"stopping on an error in the {topic} callback: {type(exc).__name__}: {exc}")
        return super().create_subscription(msg_type, topic, guarded, qos_profile, **kwargs)

    def destroy_node(self) -> None:
        if self.lc in (INACTIVE, ACTIVE):  # what setup made beyond ROS entities (a bag, a hidden node) goes first
            try:
                self.teardown()
            except Exception as exc:  # noqa: BLE001 - one line; the node still goes
                self.get_logger().error(f"cleanup at exit: {exc}")
        super().destroy_node()

    def fail(self, what: str, code: int = 1) -> None:
        if self.error is None:
            self.error = what
            self.exit_code = code
            self.get_logger().error(what)

    def done(self) -> bool:
        """Nothing left to do: the process may end (an error, shutdown, or, a node that started itself, the run it
        belongs to ended: nodes/follow.py)."""
        return self.error is not None or self.lc == FINALIZED or (
            self.follow is not None and self.follow.ended is not None)

    def poll(self) -> None:
        """Runs between spins (timeouts, start-up checks, ticks)."""

    def realtime_request(self) -> tuple[int, list[int], bool] | None:
        """(SCHED_FIFO priority, CPUs, lock memory) this node asks of its process in sync realtime, or None."""
        if "realtime_priority" not in self._specs or self.param("sync") != "realtime":
            return None
        return self.param("realtime_priority"), list(self.param("cpu_affinity")), self.param("lock_memory")

    def next_deadline(self) -> float | None:
        """The monotonic time poll() must run at (the spin wakes up for it), or None."""
        return None

    def request_stop(self, reason: str) -> None:
        """A stop was asked for (a signal, or the run's end): stop stepping, then deliver what is in flight."""
        if self.flush_until is None:
            self.flush_until = time.monotonic() + ACK_LIMIT_S

    def finishing(self) -> bool:
        """Still delivering: a reliable reader (the recorder) has not acknowledged every sample yet. A writer that
        went away earlier would take those samples with it (the tail of a bag would be lost)."""
        return self.flush_until is not None and time.monotonic() < self.flush_until and not self.all_acked()

    def all_acked(self) -> bool:
        """Whether every matched reliable reader has acknowledged everything this node published (a non-blocking
        poll, so that in the composed graph the other nodes keep spinning meanwhile)."""
        zero = Duration(seconds=0)
        return all(p.wait_for_all_acked(zero) for p in self.publishers
                   if not p.topic_name.endswith(("/rosout", "/parameter_events")))


def status_message_type():
    from diagnostic_msgs.msg import DiagnosticArray

    return DiagnosticArray
