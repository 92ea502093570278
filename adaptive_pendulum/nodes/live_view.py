"""live_view: the graph's topics, live, in Foxglove (or Lichtblick), over the Foxglove WebSocket protocol.

A Foxglove WebSocket server (the Foxglove SDK for Python, subprotocol `foxglove.sdk.v1`) in the node's process:

- every topic of the graph in the node's namespace (and its /clock) is advertised as a channel with message
  encoding `cdr` and a `ros2msg` schema, the rosbag2-style concatenated definition of the installed .msg files
  (wire/definitions.py); its messages go to the clients raw, as the middleware delivered them;
- decimated to `max_hz` per topic (live): at each tick the newest message of each data topic is forwarded, if one
  came, and at most max_hz per second of simulated time on average since the topic's newest subscription (a run
  slower than real time would otherwise send a viewer more than max_hz per second of its time, /clock: Lichtblick
  counts rates so, and over 60 Hz it alerts "High frequency topics detected"); diagnostics, parameter events and
  logs (rare, and each one matters) pass in full. A new client gets its first messages 5 s after it subscribed;
- a topic is subscribed only while a client subscribes to its channel, BEST_EFFORT with a KEEP_LAST history
  (wire/qos.py TAP), from a second node that is never spun: the middleware keeps the newest sample, the view takes
  it at its own rate, so no Python runs per sample and neither a slow client nor the view itself can hold a writer
  of the graph back (its topics are RELIABLE, KEEP_ALL);
- /clock is the Foxglove time (Time capability), so panels follow simulated time, live and in replay; each
  message's log time is the simulated time of the sample it belongs to;
- the Parameters capability shows the parameters of `parameter_nodes` (default: the controllers and the live
  view) as `/node.parameter`; a set from the Foxglove panel goes to the node's own parameter service (rclpy's
  AsyncParameterClient), so it is validated as `ros2 param set` is, and a refusal comes back to the panel as a
  warning with the node's reason, the value left as it was;
- `live_view/parameters` and `live_view/tracking` (JSON channels) carry what the topics do not: the estimates
  against their true values with the relative errors, and the tracking error (core/monitor.py), from the plant's
  parameters (asked for, or read from the parameter events of a replayed bag). Their JSON schemas use only what
  the Foxglove app's and Lichtblick's JSON-schema readers take (objects with `properties`, "number", arrays of
  numbers; no union types): a value that does not exist (the relative error of a zero true value, a NaN) is left
  out of the message, never null.

A port in use or a bad parameter (max_hz:=0) is one line and exit code 2.
"""

from __future__ import annotations

import queue
import sys
import time

from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy

from ..core.errors import BadInput
from ..deploy.middleware import observe_over_udp
from ..graph import LIVE_VIEW
from ..graph import CONTROLLERS, PENDULUM_PLANT
from ..wire import cdr, qos
from ..wire import topics as T
from ..wire.definitions import definition
from .live_derived import Derived
from .live_parameters import SET_TIMEOUT_S, ParameterBridge, SetRequest
from .process import run_node
from .messages import message_class
from .params import ParametrizedNode, StartupError
from .qos import profile

try:
    import foxglove
    from foxglove.websocket import Capability, ServerListener, StatusLevel
except ImportError:  # the node says so at start; everything else of the package works without it
    foxglove, ServerListener = None, object

EVENT_TYPES = (T.DIAGNOSTIC_TYPE, T.PARAMETER_EVENT_TYPE, "rcl_interfaces/msg/Log")
SERVICE_PERIOD_S = 0.02  # requests from the server's threads, parameter replies: handled this often
DISCOVERY_PERIOD_S = 1.0  # the graph's topics and nodes are looked at this often
VIEWER_HOLD_S = 5.0  # a new viewer gets a topic's messages from this many wall seconds on (see LiveView._due)
EVENT_HOLD = 10  # and its events from this many 1/max_hz of simulated time after that
class _Stream:
    """One topic: its channel, its tap (a subscription of the taps node, while anyone wants it), its counts."""

    __slots__ = ("name", "type", "channel", "tap", "wants", "event", "time_of", "forwarded", "last", "read",
                 "since", "anchor", "count")

    def __init__(self, name: str, typ: str, channel):
        self.name, self.type, self.channel = name, typ, channel
        self.tap = None
        self.wants: set = set()  # client ids subscribed to the channel, and the derived channels that read it
        self.event = typ in EVENT_TYPES
        self.time_of = cdr.sample_time_reader(typ)
        self.forwarded = 0
        self.last = None  # the newest raw message taken
        self.read = cdr.multi_array_reader() if typ == T.MULTI_ARRAY_TYPE else cdr.joint_state_reader()
        self.since = 0.0  # when the newest viewer first subscribed to anything (monotonic s; see LiveView._due)
        self.anchor: int | None = None  # the simulated time (ns) it counts from (-1: no limit), and the count
        self.count = 0


class _Listener(ServerListener):
    """The server's callbacks, in the server's own threads: they only queue work for the node, or read its cache
    (the others are the SDK's defaults)."""

    def __init__(self, view: "LiveView"):
        self.view = view

    def on_subscribe(self, client, channel) -> None:
        self.view.requests.put(("subscribe", client.id, channel.topic))

    def on_unsubscribe(self, client, channel) -> None:
        self.view.requests.put(("unsubscribe", client.id, channel.topic))

    def on_get_parameters(self, client, param_names, request_id=None):
        bridge = self.view.bridge
        with bridge.lock:
            return [p for p in bridge.fox_parameters() if not param_names or p.name in param_names]

    def on_set_parameters(self, client, parameters, request_id=None):
        """Waits (in the server's thread) until the nodes' parameter services have answered."""
        bridge = self.view.bridge
        req = SetRequest(parameters)
        self.view.requests.put(("set", req))
        if req.done.wait(SET_TIMEOUT_S):
            return req.reply
        names = {p.name for p in parameters}
        bridge.status(f"no answer to the set of {', '.join(sorted(names))} within {SET_TIMEOUT_S:g} s",
                     StatusLevel.Error)
        with bridge.lock:
            return [p for p in bridge.fox_parameters() if p.name in names]


class LiveView(ParametrizedNode):
    node_key = LIVE_VIEW

    def __init__(self, **kwargs):
        # The node's clock is never needed (message times come from the messages, Foxglove time from /clock): no
        # /clock TimeSource, and the ticks run on wall time also where the graph's arguments set use_sim_time.
        overrides = [Parameter("use_sim_time", value=False)] + list(kwargs.pop("parameter_overrides", None) or [])
        super().__init__(parameter_overrides=overrides, **kwargs)

    server = taps = None

    def setup(self) -> None:
        """configure: the Foxglove server on its port, the taps node, the timers."""
        if foxglove is None:
            raise StartupError("live_view needs the Foxglove SDK for Python: pip install foxglove-sdk")
        self.ns = self.get_namespace().rstrip("/")
        self.clock_topic = self.resolve_topic_name("/clock")
        self.sources = (self.resolve_topic_name(T.ESTIMATES), self.resolve_topic_name(T.JOINT_STATES))
        exposed = [n for n in self.param("parameter_nodes") if n] or [*CONTROLLERS, self.get_name()]
        self.exposed = [n if n.startswith("/") else f"{self.ns}/{n}" for n in exposed]
        self.plant = f"{self.ns}/{PENDULUM_PLANT}"
        self.requests: queue.SimpleQueue = queue.SimpleQueue()  # from the server's threads
        self.streams: dict[str, _Stream] = {}
        self.skipped: dict[str, str] = {}  # topic -> why it is not served
        self.first_seen: dict[int, float] = {}  # client id -> when it first subscribed (monotonic s; see _due)
        self.clock_ns = 0
        self.clock_wall = -1.0  # when the newest /clock was taken (monotonic s)
        self.clock_sent = -1
        self.ticks = 0
        self.cpu0, self.wall0 = time.process_time(), time.monotonic()
        self.taps = Node(f"{self.get_name()}_taps", namespace=self.get_namespace() or "/", context=self.context,
                         use_global_arguments=False, start_parameter_services=False, enable_rosout=False,
                         parameter_overrides=[Parameter("use_sim_time", value=False)])
        self.context_fx = foxglove.Context()
        address, port = self.param("address"), self.param("port")
        try:
            self.server = foxglove.start_server(
                name=f"adaptive_pendulum {self.get_fully_qualified_name()}", host=address, port=port,
                capabilities=[Capability.Time, Capability.Parameters], supported_encodings=["cdr", "json"],
                server_listener=_Listener(self), context=self.context_fx)
        except RuntimeError as exc:
            why = str(exc).split(": ", 1)[-1]
            raise StartupError(f"cannot serve the live view on {address}:{port}: {why}") from None
        self.port = self.server.port
        self.bridge = ParameterBridge(self, self.server, self.exposed, self.plant)
        self.url = f"ws://{address}:{self.port}"
        self.derived = Derived(self.get_fully_qualified_name(),
                               lambda topic, schema: foxglove.Channel(topic, schema=schema, context=self.context_fx),
                               lambda: self.bridge.values_of(self.plant))
        self.events = self._stream(self.resolve_topic_name(T.PARAMETER_EVENTS), T.PARAMETER_EVENT_TYPE)
        self.events.wants.add("cache")  # always: the parameter cache and the monitor follow every change
        self._tap(self.events)
        self.tick_timer = self.create_timer(1.0 / self.param("max_hz"), self._tick)
        self.create_timer(SERVICE_PERIOD_S, self._service)
        self.next_discovery = 0.0
        print(f"live_view: serving {self.url} (Foxglove WebSocket, subprotocol foxglove.sdk.v1); "
              f"topics of {self.ns or '/'}, at most {self.param('max_hz'):g} Hz each", flush=True)

    # --- streams and taps ---------------------------------------------------------------------------------------
    def _stream(self, name: str, typ: str) -> _Stream:
        s = self.streams.get(name)
        if s is None:
            s = self.streams[name] = _Stream(name, typ, None)
        return s

    def _in_scope(self, name: str) -> bool:
        if name == self.clock_topic:
            return True
        if any(part.startswith("_") for part in name.split("/")):
            return False
        return not self.ns or name.startswith(self.ns + "/")

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if not self._in_scope(name) or name in self.skipped:
                continue
            s = self.streams.get(name)
            if s is not None and s.channel is not None:
                continue
            if len(types) != 1:
                self._skip(name, f"it has {len(types)} types ({', '.join(types)})")
                continue
            try:
                message_class(types[0])
                schema = foxglove.Schema(name=types[0], encoding="ros2msg", data=definition(types[0]).encode())
            except BadInput as exc:
                self._skip(name, str(exc))
                continue
            s = self._stream(name, types[0])
            s.channel = foxglove.Channel(name, schema=schema, message_encoding="cdr", context=self.context_fx)

    def _skip(self, name: str, why: str) -> None:
        self.skipped[name] = why
        self.get_logger().warning(f"not serving {name}: {why}")

    def _tap(self, s: _Stream) -> None:
        """Subscribe (raw) while anyone wants the topic, not otherwise."""
        if s.wants and s.tap is None:
            why = _open_tap(self.taps, s)
            if why:  # secure mode (#22): the enclave grants the graph's topics, not a managed node's ~/transition_event
                self._skip(s.name, why)
        elif not s.wants and s.tap is not None:
            self.taps.destroy_subscription(s.tap)
            s.tap = None
            s.last = None

    def _want(self, topic: str, who, on: bool, since: float | None = None) -> None:
        s = self.streams.get(topic)
        if s is None:
            return
        if on and who not in s.wants and since is not None:
            s.since, s.anchor = max(s.since, since), None  # a new viewer: count from its time (see _due)
        (s.wants.add if on else s.wants.discard)(who)
        self._tap(s)

    def _on_client(self, op: str, client_id: int, topic: str) -> None:
        on = op == "subscribe"
        since = self.first_seen.setdefault(client_id, time.monotonic())
        if topic in self.derived:
            clients = self.derived.clients[topic]
            new = on and client_id not in clients
            (clients.add if on else clients.discard)(client_id)
            name, typ = self.derived.source[topic]
            source = self.resolve_topic_name(name)
            if source not in self.streams:
                self._stream(source, typ)
            self._want(source, topic, bool(clients))
            if new:  # a new viewer of the derived channel: its source waits too (see _due)
                s = self.streams[source]
                s.since, s.anchor = max(s.since, since), None
        else:
            self._want(topic, client_id, on, since)
        clients = any(isinstance(w, int) for s in self.streams.values() for w in s.wants) \
            or self.derived.watched()
        if clients and self.clock_topic not in self.streams:
            self._stream(self.clock_topic, T.CLOCK_TYPE)
        self._want(self.clock_topic, "time", clients)

    # --- the tick: forward the newest message of each tapped topic ----------------------------------------------
    def _tick(self) -> None:
        self.ticks += 1
        clock = self.streams.get(self.clock_topic)
        if clock is not None and clock.tap is not None:
            data = _take(clock.tap, newest=True)
            if data is not None:
                self.clock_ns = cdr.sample_time_reader(T.CLOCK_TYPE)(data) or self.clock_ns
                self.clock_wall = time.monotonic()
                self._forward(clock, data, self._watched(clock) and self._due(clock))
        if self.clock_ns != self.clock_sent:
            self.server.broadcast_time(self.clock_ns)
            self.clock_sent = self.clock_ns
        for s in list(self.streams.values()):
            if s.tap is None or s is clock:
                continue
            if s.event:  # held in the tap until due (the parameter events: taken at once, for the cache)
                while (s is self.events or self._due(s)) and (data := _take(s.tap, newest=False)) is not None:
                    self._forward(s, data, self._watched(s) and self._due(s))
            else:
                data = _take(s.tap, newest=True)
                if data is not None:
                    self._forward(s, data, self._watched(s) and self._due(s))

    def _watched(self, s: _Stream) -> bool:
        """A client subscribes to the topic's channel, or to a channel derived from it."""
        return any(isinstance(w, int) or w in self.derived for w in s.wants)

    def _due(self, s: _Stream) -> bool:
        """Whether the viewers get the message taken now. Lichtblick counts a topic's messages per second of its
        time (/clock) since its first time, and alerts over 60 Hz; the time it divides by lags the clock by its
        rendering (seconds, on a busy machine). So: nothing until VIEWER_HOLD_S after a new viewer's first
        subscription (that lag, in wall time: in simulated time it scales as the run's pace does; a panel added
        later subscribes with no wait), then, counted from the time A then (a /clock taken since, where the graph
        has one), the n-th message of a data topic once the time is A + n/max_hz or later, and events from
        A + EVENT_HOLD/max_hz on (the plant's reports come in twos) at their own rate."""
        period = 1e9 / self.param("max_hz")
        if s.anchor is None:
            if time.monotonic() - s.since < VIEWER_HOLD_S:
                return False
            fresh = self.clock_wall > s.since
            if not fresh and self.count_publishers(self.clock_topic):
                return False  # wait for the viewer's time
            s.anchor, s.count = (self.clock_ns if fresh else -1), 0
        if s.anchor < 0:  # the graph has no /clock: the viewer counts in wall time, one message per tick at most
            return True
        if s.event:
            return self.clock_ns >= s.anchor + EVENT_HOLD * period
        if self.clock_ns < s.anchor + (s.count + 1) * period:  # the viewer's time, not the message's (ahead)
            return False
        s.count += 1
        return True

    def _forward(self, s: _Stream, data: bytes, send: bool) -> None:
        """A message taken: to the parameter cache (events), and if `send` to the clients (and derived)."""
        t = s.time_of(data)
        t = self.clock_ns if t is None else t
        s.last = data
        if send and s.channel is not None and any(isinstance(w, int) for w in s.wants):
            s.channel.log(data, log_time=t)
            s.forwarded += 1
        if s is self.events:
            if self.bridge.on_parameter_event(data) == self.plant:
                self.derived.reset()
        elif send and s.name in self.sources:
            try:
                self.derived.log(s.type == T.MULTI_ARRAY_TYPE, s.read(data), t)
            except ValueError as exc:  # not the contract's layout: nothing to derive from it
                self.get_logger().warning(f"{s.name}: {exc}", throttle_duration_sec=10.0)

    # --- the service timer: the server's requests, discovery, parameters ----------------------------------------
    def _service(self) -> None:
        while True:
            try:
                item = self.requests.get_nowait()
            except queue.Empty:
                break
            if item[0] == "set":
                self.bridge.set(item[1])
            else:
                self._on_client(*item)
        if "max_hz" in self.changed:
            self.changed.discard("max_hz")
            for s in self.streams.values():  # counted anew at the new rate (see _due)
                if s.anchor is not None and s.anchor >= 0:
                    s.anchor, s.count = self.clock_ns, 0
            self.destroy_timer(self.tick_timer)
            self.tick_timer = self.create_timer(1.0 / self.param("max_hz"), self._tick)
        now = time.monotonic()
        if now >= self.next_discovery:
            self.next_discovery = now + DISCOVERY_PERIOD_S
            self._discover()
            self.bridge.fetch(now)

    # --- the end ----------------------------------------------------------------------------------------------------
    def summary(self) -> str:
        per = ", ".join(f"{s.name} {s.forwarded}" for s in self.streams.values() if s.forwarded)
        total = sum(s.forwarded for s in self.streams.values())
        wall, cpu = time.monotonic() - self.wall0, time.process_time() - self.cpu0
        return (f"live_view: forwarded {total} messages ({per or 'none'}), {self.derived.count} derived; "
                f"{self.ticks} ticks in {wall:.1f} s; CPU {cpu:.2f} s")

    def teardown(self) -> None:
        """cleanup (and the end of the process): the server stopped, the taps node gone."""
        server, self.server = self.server, None
        if server is not None:
            server.stop()
            print(self.summary(), flush=True)
        taps, self.taps = self.taps, None
        if taps is not None:
            taps.destroy_node()


def _open_tap(taps: Node, s: _Stream) -> str | None:
    """Subscribe the topic's tap (raw); when the middleware refuses the reader, why (and the topic is no longer
    offered: its channel closed, nobody wants it)."""
    try:
        s.tap = taps.create_subscription(message_class(s.type), s.name, _never, profile(_tap_qos(taps, s)), raw=True)
        return None
    except RCLError as exc:
        if s.channel is not None:
            s.channel.close()
            s.channel = None
        s.wants.clear()
        return (f"the middleware refused a reader of it ({str(exc).split(', at /')[0]}; in secure mode the live "
                "view's enclave allows the graph's topics only)")


def _tap_qos(taps: Node, s: _Stream) -> dict:
    """TAP for data, TAP_EVENTS for events; diagnostics latched (TAP_STATUS) where every writer keeps them for late
    joiners (the graph's, a replayed bag's: the reports published before a viewer came)."""
    if s.type == T.DIAGNOSTIC_TYPE and (writers := taps.get_publishers_info_by_topic(s.name)) and all(
            w.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for w in writers):
        return qos.TAP_STATUS
    return qos.TAP_EVENTS if s.event else qos.TAP


def _never(_msg) -> None:
    """The taps node is never spun: its subscriptions are read with take, at the view's rate."""


def _take(sub, newest: bool):
    """The next raw message of a tap (None if none): the newest of what is there, or the oldest."""
    data = None
    while True:
        with sub.handle:
            got = sub.handle.take_message(sub.msg_type, True)
        if got is None:
            return data
        data = got[0]
        if not newest:
            return data


def main(args=None) -> int:
    observe_over_udp()  # a frozen live view holds no writer of the graph (#19)
    return run_node(LiveView, args, prog=LIVE_VIEW)


if __name__ == "__main__":
    sys.exit(main())
