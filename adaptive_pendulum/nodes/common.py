"""What every node of the graph shares: parameters from core/parameters.py, QoS, stamps, desired buffer, spin loop."""

from __future__ import annotations

import array
import os
import signal
import sys
from collections import deque
from typing import Callable, Iterable

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.task import Future
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from builtin_interfaces.msg import Time
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..bag.cdr import joint_state_packer, joint_state_reader, multi_array_packer
from ..core.parameters import Spec, specs_for
from ..topics import JOINT_NAMES, sample_of


class StartupError(RuntimeError):
    """A node cannot start (bad parameter, missing peer): printed as one line, exit code 2."""


# RELIABLE and KEEP_ALL: in lockstep at most a few samples are in flight, and nothing may be dropped.
DATA_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1000)


def desired_qos(lookahead_blocks: int = 8) -> QoSProfile:
    """Desired blocks: TRANSIENT_LOCAL so late joiners get the blocks already published."""
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      history=HistoryPolicy.KEEP_LAST, depth=4 * lookahead_blocks + 4)


def descriptor(spec: Spec) -> ParameterDescriptor:
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    notes = []
    if spec.kind is float:
        d.dynamic_typing = True  # accept `-p duration:=2` and integer arrays; check() and coerce() make them doubles
        if not isinstance(spec.default, list) and (spec.low is not None or spec.high is not None):
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.low if spec.low is not None else -1e300),
                                                         to_value=float(spec.high if spec.high is not None else 1e300))]
    if spec.kind is int and not isinstance(spec.default, list) and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high if spec.high is not None else 2**62))]
    if isinstance(spec.default, list) and spec.low is not None:
        notes.append(f"every element >= {spec.low:g}" + (f" and <= {spec.high:g}" if spec.high is not None else ""))
    if spec.length:
        notes.append(f"{spec.length} elements")
    if spec.choices:
        notes.append("one of: " + ", ".join(spec.choices))
    d.additional_constraints = "; ".join(notes)
    return d


class ParametrizedNode(Node):
    """A Node whose parameters are declared from the core's table and validated on every set."""

    node_key: str = ""

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self._specs = {s.name: s for s in specs_for(self.node_key or name)}
        for spec in self._specs.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        for spec in self._specs.values():
            reason = spec.check(spec.coerce(self.get_parameter(spec.name).value))
            if reason:
                raise StartupError(f"bad parameter: {reason}")
        self.add_on_set_parameters_callback(self._on_set)
        self.changed: set[str] = set()
        self.error: str | None = None
        self.exit_code = 0

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """Every callback guarded: an exception stops the node with one error line (EventsExecutor would crash)."""
        def guarded(msg, fn=callback):
            if self.error is not None:
                return
            try:
                fn(msg)
            except Exception as exc:  # noqa: BLE001 - reported, then the node stops with exit code 1
                self.error = f"{type(exc).__name__}: {exc}"
                self.exit_code = 1
                self.get_logger().error(f"stopping on an error in the {topic} callback: {self.error}")
        return super().create_subscription(msg_type, topic, guarded, qos_profile, **kwargs)

    def done(self) -> bool:
        return self.error is not None

    def param(self, name: str):
        return self._specs[name].coerce(self.get_parameter(name).value)

    def schedule(self):
        """The control period in ns and the trajectory schedule from this node's parameters."""
        from ..core.trajectory import Schedule
        from ..topics import dt_ns

        try:
            return dt_ns(self.param("dt")), Schedule(tuple(self.param("trajectory.types")), tuple(self.param("trajectory.starts")))
        except ValueError as exc:
            raise StartupError(f"bad parameter: {exc}") from None

    def _on_set(self, params) -> SetParametersResult:
        values = {}
        for p in params:
            spec = self._specs.get(p.name)
            if spec is None:
                continue  # use_sim_time and other ROS parameters
            if spec.read_only:
                return SetParametersResult(successful=False, reason=f"{p.name} is read-only (set it at start-up)")
            value = spec.coerce(p.value)
            reason = spec.check(value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            values[p.name] = value
        self.changed.update(values)  # applied at the next sample
        return SetParametersResult(successful=True)


def stamp(k: int, period_ns: int) -> Time:
    ns = k * period_ns
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def rows_message(labels: Iterable[str], rows: np.ndarray) -> Float64MultiArray:
    """Float64MultiArray with the project's layout: ("samples", n) x (labels, m); a single row has one dim."""
    labels = ",".join(labels)
    rows = np.asarray(rows, dtype=float)
    msg = Float64MultiArray()
    if rows.ndim == 1:
        msg.layout.dim = [MultiArrayDimension(label=labels, size=rows.size, stride=rows.size)]
    else:
        n, m = rows.shape
        msg.layout.dim = [MultiArrayDimension(label="samples", size=n, stride=n * m),
                          MultiArrayDimension(label=labels, size=m, stride=m)]
    msg.data = as_array(rows)
    return msg


def row_packer(labels: Iterable[str]):
    """pack(row) -> CDR bytes of rows_message(labels, row) for one row (published raw on the hot path)."""
    labels = tuple(labels)
    return multi_array_packer([(",".join(labels), len(labels), len(labels))], len(labels))


def as_array(values) -> array.array:
    """A double sequence for a message field (array.array takes rclpy's fast path)."""
    a = array.array("d")
    a.frombytes(np.ascontiguousarray(values, dtype=float).tobytes())
    return a


class DesiredBuffer:
    """Desired samples received in blocks, by sample index; old blocks are dropped as the run advances."""

    def __init__(self, period_ns: int):
        self.period_ns = period_ns
        self.blocks: deque[tuple[int, np.ndarray]] = deque()

    def add(self, msg: Float64MultiArray) -> None:
        m = msg.layout.dim[-1].size if msg.layout.dim else 7
        rows = np.asarray(msg.data, dtype=float).reshape(-1, m)
        k0 = sample_of(int(round(rows[0, 0] * 1e9)), self.period_ns)
        self.blocks.append((k0, np.ascontiguousarray(rows[:, 1:7])))

    def get(self, k: int) -> np.ndarray | None:
        while self.blocks and self.blocks[0][0] + len(self.blocks[0][1]) <= k:
            self.blocks.popleft()
        for k0, rows in self.blocks:
            if k0 <= k < k0 + len(rows):
                return rows[k - k0]
        return None


def make_executor():
    """EventsExecutor (about 2x faster here) unless AP_EXECUTOR=single; always spun with a finite timeout."""
    if os.environ.get("AP_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def spin(nodes: list[Node], done: Callable[[], bool] = lambda: False, poll: Callable[[], None] | None = None) -> None:
    """Spin until done() or shutdown; poll() runs between spins (timeouts, start-up checks)."""
    executor = make_executor()
    for n in nodes:
        executor.add_node(n)
    never = Future()  # spin in the executor's own loop for 50 ms at a time: no Python between callbacks
    try:
        while rclpy.ok() and not done():
            executor.spin_until_future_complete(never, timeout_sec=0.05)
            if poll is not None:
                poll()
    finally:
        for n in nodes:
            executor.remove_node(n)
        executor.shutdown(timeout_sec=0.1)


def init_or_exit(args, name: str, **init_kwargs) -> int | None:
    """rclpy.init; a malformed params file or bad --ros-args is one line and exit code 2, not a traceback."""
    try:
        rclpy.init(args=args, **init_kwargs)
    except Exception as exc:  # noqa: BLE001 - RCLError and friends carry rcl's message
        text = str(exc).split(", at /")[0]
        print(f"{name}: error: {text}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    return None


def run(factory: Callable[[], Node], args=None, finish: Callable[[Node], int] | None = None) -> int:
    """A node process: init, build, spin, clean exit on SIGINT/SIGTERM; one-line errors, exit code 2 on bad input."""
    name = getattr(factory, "node_key", "") or getattr(factory, "__name__", "node")
    failed = init_or_exit(args if args is not None else sys.argv, name)
    if failed is not None:
        return failed
    node = None
    code = 0
    try:
        node = factory()
        spin([node], done=getattr(node, "done", lambda: False), poll=getattr(node, "poll", None))
        code = finish(node) if finish else getattr(node, "exit_code", 0)
    except StartupError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, "exit_code", 0) if node is not None else 0
    except ParameterException as exc:  # type errors of parameter overrides
        print(f"{name}: error: bad parameter: {exc}", file=sys.stderr)
        code = 2
    finally:
        shutdown([node] if node is not None else [])
    return code


def shutdown(nodes) -> None:
    """Destroy the nodes (last first; the recorder closes its bag here) and shut rclpy down."""
    for n in reversed(list(nodes)):
        try:
            n.destroy_node()
        except Exception as exc:  # noqa: BLE001 - one line, and the other nodes still stop
            print(f"error while stopping {n.get_name()}: {exc}", file=sys.stderr)
    rclpy.try_shutdown()


class SampleController(ParametrizedNode):
    """A controller driven by the plant's samples: joint_states at t_k plus the desired sample k -> compute(k, d, x)."""

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        from sensor_msgs.msg import JointState

        from ..topics import DESIRED, JOINT_STATES, dt_ns

        self.dt = self.param("dt")
        self.period_ns = dt_ns(self.dt)
        self.desired = DesiredBuffer(self.period_ns)
        self.waiting: deque[tuple[int, np.ndarray]] = deque()
        self.started = False
        self._effort_pack = joint_state_packer(JOINT_NAMES, effort=2)
        self._state_fields = joint_state_reader()
        self.wait_for = [n for n in self.param("wait_for_nodes") if n]
        self.create_subscription(Float64MultiArray, DESIRED, self.on_desired, desired_qos())
        self.create_subscription(JointState, JOINT_STATES, self.on_state, DATA_QOS, raw=True)

    def on_desired(self, msg: Float64MultiArray) -> None:
        self.desired.add(msg)
        self.drain()

    def on_state(self, data: bytes) -> None:
        """joint_states arrive raw: the CDR fields are read without building a message (hot path)."""
        ns, position, velocity, _ = self._state_fields(data)
        if len(position) != 2 or len(velocity) != 2:
            raise ValueError(f"a joint_states message has {len(position)} positions and {len(velocity)} velocities, expected 2 each")
        x = np.array(position[0:2] + velocity[0:2], dtype=float)
        self.waiting.append((sample_of(ns, self.period_ns), x))
        self.drain()

    def _publishers_matched(self) -> bool:
        """Before sample 0: the wait_for_nodes subscribe to each of our topics, and every subscriber discovery has
        shown is matched to our publishers (none misses the first messages)."""
        for pub in self.publishers:
            topic = pub.topic_name
            if topic.endswith(("/rosout", "/parameter_events")):
                continue
            subs = self.get_subscriptions_info_by_topic(topic)
            if any(n not in {i.node_name for i in subs} for n in self.wait_for):
                return False
            if pub.get_subscription_count() < len(subs):
                return False
        return True

    def poll(self) -> None:
        if self.waiting:
            self.drain()

    def drain(self) -> None:
        if self.waiting and not self.started:
            if not self._publishers_matched():
                return
            self.started = True
        while self.waiting:
            k, x = self.waiting[0]
            d = self.desired.get(k)
            if d is None or not self.ready(k):
                return
            self.waiting.popleft()
            self.compute(k, d, x)

    def ready(self, k: int) -> bool:
        """Whether sample k can be computed now (Craig waits for the acceleration of sample k-1)."""
        return True

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        raise NotImplementedError

    def effort_message(self, k: int, u: np.ndarray) -> bytes:
        """The CDR bytes of a JointState stamped t_k with effort u, published raw (no message object)."""
        return self._effort_pack(k * self.period_ns, u)
