"""The live view's Parameters capability (nodes/live_view.py): the parameters of the exposed nodes as Foxglove
parameters, and a client's set sent to each node's own parameter service (rclpy's AsyncParameterClient), so it is
validated as `ros2 param set` is; a refusal goes back to the client as a warning with the node's reason, the value
left as it was."""

from __future__ import annotations

import threading

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy._rclpy_pybind11 import RCLError
from rclpy.serialization import deserialize_message

from ..bag.params import python_value
from ..core.errors import BadInput

try:
    from foxglove.websocket import StatusLevel
except ImportError:  # the live view says so at start
    StatusLevel = None

SET_TIMEOUT_S = 5.0  # a set from a client gives up after this (the node's service did not answer)


class SetRequest:
    """A set from a client, waiting in the server's thread for the node's services to answer."""

    def __init__(self, params):
        self.params = params
        self.reply: list = []
        self.done = threading.Event()
        self.pending = 0


class ParameterBridge:
    """The parameter cache of the exposed nodes and of the plant (the monitor's true values), filled from their
    services and from the parameter events; read by the server's threads under `lock`, written by the node's."""

    def __init__(self, node: Node, server, exposed: list[str], plant: str):
        self.node, self.server, self.exposed, self.plant = node, server, exposed, plant
        self.lock = threading.Lock()
        self.cache: dict[str, dict[str, tuple[int, object]]] = {}  # node fqn -> name -> (ROS type, value)
        self.fetching: dict[str, float] = {}  # node fqn -> when its parameters were asked for
        self.fetched: set[str] = set()
        self.clients: dict[str, AsyncParameterClient] = {}
        self.refused: dict[str, str] = {}  # node fqn -> why the middleware refused a client of its services

    def values_of(self, fqn: str) -> dict:
        with self.lock:
            return {k: v for k, (_, v) in self.cache.get(fqn, {}).items()}

    def client(self, fqn: str) -> AsyncParameterClient | None:
        """The node's parameter client; None (said once, in one line) when the middleware refuses it: in secure
        mode (#22) the live view's enclave grants the parameter services of deploy/security.py LIVE_PARAMETER_NODES
        only."""
        if fqn not in self.clients and fqn not in self.refused:
            try:
                self.clients[fqn] = AsyncParameterClient(self.node, fqn)
            except RCLError as exc:
                why = str(exc).split(", at /")[0]
                self.refused[fqn] = f"the middleware refused a client of its parameter services ({why})"
                self.node.get_logger().error(f"not showing the parameters of {fqn}: {self.refused[fqn]}; in secure "
                                             "mode the live view's enclave must allow them")
        return self.clients.get(fqn)

    def fetch(self, now: float) -> None:
        """Ask every node of interest that is up for its parameters (again after 2 s without an answer)."""
        up = {f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces()}
        wanted = set(self.exposed) | {self.plant}  # the plant: the true values and the trajectory (the monitor)
        for fqn in sorted(wanted - self.fetched - set(self.refused)):
            if fqn not in up or now - self.fetching.get(fqn, -1e9) < 2.0:
                continue
            cli = self.client(fqn)
            if cli is None or not cli.services_are_ready():
                continue
            self.fetching[fqn] = now
            cli.list_parameters().add_done_callback(lambda f, fqn=fqn, at=now: self._on_list(fqn, f, at))

    def _on_list(self, fqn: str, fut, at: float) -> None:
        if fut.result() is None or self.fetching.get(fqn) != at:
            return
        names = list(fut.result().result.names)
        self.client(fqn).get_parameters(names).add_done_callback(
            lambda f: self._on_get(fqn, names, f, at))

    def _on_get(self, fqn: str, names: list[str], fut, at: float) -> None:
        if fut.result() is None or self.fetching.get(fqn) != at:
            return
        with self.lock:
            known = self.cache.setdefault(fqn, {})
            for name, v in zip(names, fut.result().values):
                known.setdefault(name, (v.type, python_value(v)))  # a parameter event that came first wins
        self.fetched.add(fqn)
        self._publish_values(fqn, names)

    def on_parameter_event(self, data: bytes) -> str:
        """A parameter event into the cache (and to the clients, for an exposed node); the node it is of."""
        from rcl_interfaces.msg import ParameterEvent

        event = deserialize_message(data, ParameterEvent)
        changed = []
        with self.lock:
            known = self.cache.setdefault(event.node, {})
            for p in list(event.new_parameters) + list(event.changed_parameters):
                known[p.name] = (p.value.type, python_value(p.value))
                changed.append(p.name)
            for p in event.deleted_parameters:
                known.pop(p.name, None)
        self._publish_values(event.node, changed)
        return event.node

    def _publish_values(self, fqn: str, names: list[str]) -> None:
        if fqn not in self.exposed or not names:
            return
        with self.lock:
            known = self.cache.get(fqn, {})
            params = [fox_parameter(f"{fqn}.{n}", *known[n]) for n in names if n in known]
        self.server.publish_parameter_values(params)

    def fox_parameters(self) -> list:
        """Every exposed parameter as a Foxglove Parameter (under self.lock)."""
        return [fox_parameter(f"{fqn}.{name}", ptype, value) for fqn in self.exposed
                for name, (ptype, value) in sorted(self.cache.get(fqn, {}).items())]

    def set(self, req: SetRequest) -> None:
        """A client's set: one SetParameters call per node, through the node's own service."""
        by_node: dict[str, list] = {}
        for fp in req.params:
            fqn, _, name = fp.name.partition(".")
            if fqn not in self.exposed or not name:
                self._refuse(req, fp.name, f"not a parameter of {', '.join(self.exposed)}")
                continue
            with self.lock:
                ptype = self.cache.get(fqn, {}).get(name, (None, None))[0]
            try:
                by_node.setdefault(fqn, []).append(ros_parameter(name, fp.get_value(), ptype))
            except BadInput as exc:
                self._refuse(req, fp.name, str(exc))
        req.pending = len(by_node)
        if not by_node:
            req.done.set()
        for fqn, params in by_node.items():
            cli = self.client(fqn)
            if cli is None or not cli.services_are_ready():
                why = self.refused.get(fqn, f"{fqn} is not running (no parameter service)")
                for p in params:
                    self._refuse(req, f"{fqn}.{p.name}", why)
                self._answered(req)
                continue
            cli.set_parameters(params).add_done_callback(lambda f, fqn=fqn, params=params:
                                                         self._on_set_reply(req, fqn, params, f))

    def _on_set_reply(self, req: SetRequest, fqn: str, params: list, fut) -> None:
        results = fut.result().results if fut.result() is not None else []
        for p, r in zip(params, results):
            if r.successful:
                msg = p.to_parameter_msg()
                with self.lock:
                    self.cache.setdefault(fqn, {})[p.name] = (msg.value.type, python_value(msg.value))
                    req.reply.append(fox_parameter(f"{fqn}.{p.name}", *self.cache[fqn][p.name]))
            else:
                self._refuse(req, f"{fqn}.{p.name}", r.reason or "refused")
        self._answered(req)

    def _answered(self, req: SetRequest) -> None:
        req.pending -= 1
        if req.pending <= 0:
            req.done.set()

    def _refuse(self, req: SetRequest, full: str, reason: str) -> None:
        """The value stays as it was: the reply carries the current one, the reason goes to the client."""
        fqn, _, name = full.partition(".")
        with self.lock:
            current = self.cache.get(fqn, {}).get(name)
            if current is not None:
                req.reply.append(fox_parameter(full, *current))
        self.status(f"refused {full}: {reason}", StatusLevel.Warning)
        self.node.get_logger().warning(f"a client's set of {full} was refused: {reason}")

    def status(self, message: str, level) -> None:
        self.server.publish_status(message, level)


def fox_parameter(name: str, ptype: int, value):
    """A ROS parameter value as a Foxglove Parameter (doubles keep their type, also when whole)."""
    from foxglove import Parameter as FoxParameter, ParameterType

    t = Parameter.Type
    if value is None:
        return FoxParameter(name)
    if ptype == t.DOUBLE:
        return FoxParameter(name, value=float(value), type=ParameterType.Float64)
    if ptype == t.DOUBLE_ARRAY:
        return FoxParameter(name, value=[float(v) for v in value], type=ParameterType.Float64Array)
    if ptype == t.BYTE_ARRAY:
        return FoxParameter(name, value=bytes(value), type=ParameterType.ByteArray)
    return FoxParameter(name, value=list(value) if isinstance(value, (list, tuple)) else value)


def ros_parameter(name: str, value, ptype: int | None) -> Parameter:
    """A value from a client as an rclpy Parameter, in the parameter's declared type where the value is one:
    JSON does not tell 2 from 2.0. Anything else goes to the node as it is, and the node decides."""
    t = Parameter.Type
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    if ptype == t.DOUBLE and number(value):
        return Parameter(name, t.DOUBLE, float(value))
    if ptype == t.DOUBLE_ARRAY and isinstance(value, list) and all(number(v) for v in value):
        return Parameter(name, t.DOUBLE_ARRAY, [float(v) for v in value])
    if ptype == t.INTEGER and isinstance(value, float) and value.is_integer():
        return Parameter(name, t.INTEGER, int(value))
    if isinstance(value, list) and not value and ptype is not None:
        return Parameter(name, t(ptype), [])
    try:
        return Parameter(name, value=value)
    except (TypeError, ValueError):
        raise BadInput(f"{name}: {value!r} is not a ROS parameter value") from None
