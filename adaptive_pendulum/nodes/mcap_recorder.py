"""mcap_recorder: records the graph's topics, as they arrive (raw CDR), into a rosbag2 (Jazzy) MCAP bag directory.

Each message's log time is the simulated time of the sample it belongs to (stamp, or element 0 of a
Float64MultiArray row; /parameter_events: the latest sample time seen), so a bag's analysis is deterministic;
the node's clock is never read (use_sim_time is forced false: no /clock TimeSource on the hot path).
Subscriptions are RELIABLE and KEEP_ALL; chunks go to the file as soon as they are full (or `flush_period`
old), so a killed recorder leaves every finished chunk readable. The parameters of nodes already up are
queried (rcl_interfaces GetParameters) and stored as one ParameterEvent per node on /parameter_events.

Stop it with SIGINT or SIGTERM: it keeps recording until nothing arrived for `drain_idle` s (at most
`drain_max` s), then writes the summary and metadata.yaml, prints one line with the counts and exits 0.
"""

from __future__ import annotations

import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import IntegerRange, FloatingPointRange, ParameterDescriptor, SetParametersResult
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from .. import topics as T
from ..bag import BagError, cdr
from ..bag.params import apply_event, parameter_event, python_value
from ..bag.writer import BagWriter, qos_entry
from ..core.parameters import FF, PD, PLANT, TRAJ
from .common import StartupError, init_or_exit, make_executor, shutdown

PARAMETER_EVENTS = "/parameter_events"
GRAPH_NODES = [TRAJ, PLANT, PD, FF]
# Durability of the contract's topics as their publishers offer it (desired blocks are latched for late joiners).
LATCHED = {T.DESIRED}


def _desc(text: str, *, low=None, high=None, integer=False, read_only=True) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None and integer:
        d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high))]
    elif low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    return d


def default_topics() -> list[str]:
    """Every topic of the graph (topics.py, relative to the recorder's namespace; /clock absolute) and /parameter_events."""
    return [("/" + t if t == T.CLOCK else t) for t in T.TYPES] + [PARAMETER_EVENTS]


def _type_of(name: str) -> str | None:
    key = name.lstrip("/") if name.lstrip("/") == T.CLOCK else name
    if name == PARAMETER_EVENTS:
        return cdr.PARAMETER_EVENT
    return T.TYPES.get(key)


def _msg_class(type_name: str):
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _qos_of(profile) -> dict:
    """An rclpy QoSProfile as a rosbag2 v9 offered_qos_profiles entry."""
    def dur(d):
        ns = d.nanoseconds
        if ns <= 0 or ns >= 0x7FFFFFFFFFFFFFFF:
            return {"sec": 9223372036, "nsec": 854775807} if ns else None
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    def name(p):
        return p.name.lower()

    return qos_entry(history=name(profile.history), depth=profile.depth, reliability=name(profile.reliability),
                     durability=name(profile.durability), deadline=dur(profile.deadline), lifespan=dur(profile.lifespan),
                     liveliness=name(profile.liveliness),
                     liveliness_lease_duration=dur(profile.liveliness_lease_duration),
                     avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


class _Stream:
    """One recorded topic: its name, type and channel, and the subscription callback that writes it."""

    __slots__ = ("name", "type", "cid", "clock_like", "callback")

    def __init__(self, recorder: "McapRecorder", name: str, typ: str, clock_like: bool):
        self.name, self.type, self.cid, self.clock_like = name, typ, None, clock_like
        self.callback = recorder.stream_callback(self)


class McapRecorder(Node):
    def __init__(self, **kwargs):
        # Log times come from the messages, never from the node's clock: no /clock TimeSource (its callback costs
        # CPU every clock_every samples) even where the graph's common arguments set use_sim_time.
        overrides = [Parameter("use_sim_time", value=False)] + list(kwargs.pop("parameter_overrides", None) or [])
        super().__init__("mcap_recorder", parameter_overrides=overrides, **kwargs)
        self.error: str | None = None
        p = self.declare_parameter
        p("output", "bag", _desc("Bag directory to write (<dir>/metadata.yaml and <dir>/<dir>_0.mcap)"))
        p("topics", default_topics(), _desc("Topics to record (relative names resolve in the recorder's namespace); "
                                            "types come from topics.py or, for other topics, from the graph"))
        p("nodes", GRAPH_NODES, _desc("Nodes (names in the recorder's namespace) whose parameters are queried at start"))
        p("scenario", "", _desc("Scenario name stored in the bag (custom_data)"))
        p("overwrite", False, _desc("Replace a bag already in `output`"))
        p("chunk_size", 1 << 20, _desc("Bytes per MCAP chunk (a chunk is written when full)", low=1024, high=1 << 30, integer=True))
        p("flush_period", 1.0, _desc("Write a partly filled chunk once it is this many wall s old", low=0.01, high=3600.0))
        p("drain_idle", 0.5, _desc("On stop: close once nothing arrived for this many wall s", low=0.0, high=60.0, read_only=False))
        p("drain_max", 10.0, _desc("On stop: close after at most this many wall s", low=0.0, high=3600.0, read_only=False))
        self.add_on_set_parameters_callback(self._on_set)
        gp = self.get_parameter
        try:
            self.writer = BagWriter(gp("output").value, chunk_size=gp("chunk_size").value, overwrite=gp("overwrite").value,
                                    library="adaptive_pendulum mcap_recorder",
                                    custom_data={"scenario": gp("scenario").value, "source": "graph"})
        except (BagError, OSError) as exc:
            raise StartupError(f"cannot write the bag: {exc}") from None
        self.flush_period = gp("flush_period").value
        self.chunk_opened: tuple[float, int] | None = None  # (wall time, chunks written) when housekeeping saw data
        self.subs: dict[str, _Stream] = {}
        self.pending_types: dict[str, None] = {}
        for name in gp("topics").value:
            typ = _type_of(name)
            if typ is None:
                self.pending_types[name] = None  # subscribed once the graph shows its type
            else:
                self._subscribe(name, typ)
        self.to_snapshot = {n for n in gp("nodes").value if n}
        self.snapshots: dict[str, str] = {}  # node fqn -> state
        self.seen_while_asking: dict[str, dict] = {}  # node fqn -> parameters set while its snapshot is pending
        self.create_timer(0.25, self._housekeeping)
        self.get_logger().info(f"recording {len(self.subs)} topics to {self.writer.dir}"
                               + (f" (waiting for the types of {', '.join(self.pending_types)})" if self.pending_types else ""))

    def _on_set(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name in ("drain_idle", "drain_max") and not (0.0 <= float(prm.value) <= 3600.0):
                return SetParametersResult(successful=False, reason=f"{prm.name} must be in [0, 3600] s")
        return SetParametersResult(successful=True)

    # --- subscriptions -----------------------------------------------------------------------------------
    def _subscribe(self, name: str, typ: str) -> None:
        """RELIABLE, KEEP_ALL; TRANSIENT_LOCAL where the contract latches, unless a publisher up now does not offer it."""
        offers = self.get_publishers_info_by_topic(self.resolve_topic_name(name))
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in offers) if offers else name in LATCHED
        durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1000,
                         durability=durability)
        full = self.resolve_topic_name(name)
        stream = _Stream(self, full, typ, clock_like=typ != cdr.PARAMETER_EVENT and name != T.DESIRED)
        self.subs[full] = stream
        self.create_subscription(_msg_class(typ), full, stream.callback, qos, raw=True)

    def stream_callback(self, s: _Stream):
        """The callback writing one topic's raw messages; log time = the sample time each carries (or the latest).

        The hot path of the recorder: everything is bound once, and the channel is opened at the first message
        (when its publishers' QoS is known)."""
        events = s.type == cdr.PARAMETER_EVENT
        time_of = cdr.sample_time_reader(s.type)
        wall_ns = time.time_ns
        put = None

        def callback(data: bytes) -> None:
            nonlocal put
            if self.error is not None:
                return
            try:
                if put is None:
                    s.cid = self._channel(s.name, s.type)
                    put = self.writer.mcap.appender(s.cid)
                if events and self.seen_while_asking:
                    self._note_event(data)
                t = time_of(data)
                put(self.latest_time() if t is None else t, data, wall_ns())
            except Exception as exc:  # noqa: BLE001 - EventsExecutor would crash; stop with what is written so far
                self.error = f"recording {s.name} failed: {type(exc).__name__}: {exc}"
                self.get_logger().error(self.error)

        return callback

    def latest_time(self) -> int:
        """The newest sample time of the clock-like streams: the log time of messages that carry none."""
        times = [self.writer.mcap.last_time(s.cid) for s in self.subs.values() if s.clock_like and s.cid is not None]
        return max([0] + [t for t in times if t is not None])

    def message_count(self) -> int:
        return self.writer.mcap.message_count

    def _note_event(self, data: bytes) -> None:
        """A set that lands while a node's snapshot is being asked for: its value wins over the reply's."""
        event = cdr.decode(cdr.PARAMETER_EVENT, data)
        if event.node in self.seen_while_asking:
            apply_event(self.seen_while_asking, event)

    def _channel(self, full: str, typ: str) -> int:
        offered = [_qos_of(i.qos_profile) for i in self.get_publishers_info_by_topic(full)]
        return self.writer.add_topic(full, typ, offered)

    # --- periodic work: partial chunks, late topic types, parameter snapshots ---------------------------
    def _housekeeping(self) -> None:
        """Every 0.25 s; a chunk is written once housekeeping has seen it open for flush_period."""
        mcap, now = self.writer.mcap, time.monotonic()
        chunks = mcap.chunk_count
        if mcap.pending == 0:
            self.chunk_opened = None
        elif self.chunk_opened is None or self.chunk_opened[1] != chunks:
            self.chunk_opened = (now, chunks)  # a new chunk since the last look
        elif now - self.chunk_opened[0] > self.flush_period:
            mcap.flush()
            self.chunk_opened = None
        if self.pending_types:
            known = dict(self.get_topic_names_and_types())
            for name in list(self.pending_types):
                full = self.resolve_topic_name(name)
                if known.get(full):
                    del self.pending_types[name]
                    self._subscribe(name, known[full][0])
        if self.to_snapshot:
            self._snapshot()

    def _snapshot(self) -> None:
        ns = self.get_namespace().rstrip("/")
        up = {f"{n_ns.rstrip('/')}/{n}" for n, n_ns in self.get_node_names_and_namespaces()}
        for name in list(self.to_snapshot):
            fqn = f"{ns}/{name}"
            if fqn in up and fqn not in self.snapshots:
                self.snapshots[fqn] = "listing"
                self.seen_while_asking[fqn] = {}
                cli = self.create_client(ListParameters, f"{fqn}/list_parameters")
                if not cli.service_is_ready():
                    self.destroy_client(cli)
                    del self.snapshots[fqn]
                    self.seen_while_asking.pop(fqn, None)
                    continue
                fut = cli.call_async(ListParameters.Request(depth=0))
                fut.add_done_callback(lambda f, fqn=fqn, cli=cli: self._on_list(fqn, cli, f))

    def _on_list(self, fqn: str, cli, fut) -> None:
        self.destroy_client(cli)
        names = list(fut.result().result.names) if fut.result() is not None else []
        get = self.create_client(GetParameters, f"{fqn}/get_parameters")
        f2 = get.call_async(GetParameters.Request(names=names))
        f2.add_done_callback(lambda f, fqn=fqn, get=get, names=names: self._on_get(fqn, get, names, f))

    def _on_get(self, fqn: str, cli, names: list[str], fut) -> None:
        self.destroy_client(cli)
        res = fut.result()
        if res is None:
            self.snapshots.pop(fqn, None)  # ask again at the next round
            self.seen_while_asking.pop(fqn, None)
            return
        values = {n: python_value(v) for n, v in zip(names, res.values)}
        values.update(self.seen_while_asking.pop(fqn, {}))  # sets that crossed the reply (notes in _note_event)
        event = parameter_event(fqn, {k: v for k, v in values.items() if v is not None}, new=True, stamp_ns=self.latest_time())
        self._events_stream().callback(cdr.encode(cdr.PARAMETER_EVENT, event))
        self.snapshots[fqn] = "done"
        self.to_snapshot.discard(fqn.rsplit("/", 1)[-1])
        self.get_logger().info(f"parameters of {fqn}: {len(values)} stored")

    def _events_stream(self) -> _Stream:
        """/parameter_events' stream (also when that topic is not recorded live)."""
        full = self.resolve_topic_name(PARAMETER_EVENTS)
        if full not in self.subs:
            self.subs[full] = _Stream(self, full, cdr.PARAMETER_EVENT, False)
        return self.subs[full]

    # --- stop ---------------------------------------------------------------------------------------------
    def summary(self) -> str:
        counts = self.writer.mcap.counts
        per = {name: counts.get(s.cid, 0) for name, s in self.subs.items()}
        total = sum(per.values())
        per = ", ".join(f"{k} {v}" for k, v in per.items())
        return f"mcap_recorder: wrote {total} messages to {self.writer.dir} ({per})"

    def close(self) -> dict:
        return self.writer.close()

    def destroy_node(self):
        if not self.writer.closed:
            self.close()
        return super().destroy_node()


def main(args=None) -> int:
    failed = init_or_exit(args if args is not None else sys.argv, "mcap_recorder", signal_handler_options=SignalHandlerOptions.NO)
    if failed is not None:
        return failed
    stop = {"at": None, "hard": False}

    def on_signal(signum, _frame):
        if stop["at"] is not None:
            stop["hard"] = True  # a second signal: close now
        stop["at"] = time.monotonic()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    code = 0
    try:
        node = McapRecorder()
        executor = make_executor()
        executor.add_node(node)
        never = Future()  # spin inside the executor for 50 ms at a time: no Python loop between messages
        while stop["at"] is None and node.error is None:
            executor.spin_until_future_complete(never, timeout_sec=0.05)
        if stop["at"] is None:  # stopped by an error, not a signal
            stop["at"] = time.monotonic()
        idle, longest = node.get_parameter("drain_idle").value, node.get_parameter("drain_max").value
        seen, last_rx = node.message_count(), time.monotonic()
        while not stop["hard"] and time.monotonic() - stop["at"] < longest and time.monotonic() - last_rx < idle:
            executor.spin_once(timeout_sec=0.02)
            if node.message_count() != seen:
                seen, last_rx = node.message_count(), time.monotonic()
        executor.remove_node(node)
        node.close()
        print(node.summary(), flush=True)
        code = 1 if node.error is not None else 0
    except StartupError as exc:
        print(f"mcap_recorder: error: {exc}", file=sys.stderr)
        code = 2
    except rclpy.exceptions.ParameterException as exc:
        print(f"mcap_recorder: error: bad parameter: {exc}", file=sys.stderr)
        code = 2
    finally:
        shutdown([node] if node is not None else [])
    return code


if __name__ == "__main__":
    sys.exit(main())
