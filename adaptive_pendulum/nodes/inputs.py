"""A graph input accepted only from its expected node's writer (#12, #19): joint_states, desired and the
accelerations for the controllers, the torque contributions for the plant.

Before sample 0 the node waits until the graph names every writer of the topic and accepts the expected node's
(core/sync/gate.py decides; any other writer is unexpected). During the run every message is checked on the fast
path: the subscription must be matched to exactly the writers accepted (one C call; DDS matches a writer before
any of its data is taken). A message that arrives while another writer is matched is not used: the writer is
named from the graph and `on_unexpected(line)` decides (the controllers and the plant stop with that line; the
plant in `unexpected_publishers ignore` mode takes every message with its publisher GID instead, nodes/integrity.py).
"""

from __future__ import annotations

import time
from typing import Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from ..core.sync.gate import Gate
from .integrity import Bell, Taker, graph_publishers, wait_taken

UNKNOWN = "_NODE_NAME_UNKNOWN_"  # the graph's name of an endpoint whose node it has not yet learnt
NAME_WAIT_S = 1.0  # how long the graph may take to name a writer that just appeared


class Input:
    """One subscription of a node whose messages count only when they come from the expected node."""

    def __init__(self, node, msg_type, topic: str, qos_profile, handler: Callable[[bytes], None], expected: str,
                 on_unexpected: Callable[..., None]):
        self.node, self.handler, self.on_unexpected = node, handler, on_unexpected
        self.sub = node.create_subscription(msg_type, topic, self._on, qos_profile, raw=True)
        self.topic = self.sub.topic_name  # resolved (namespace, remaps): for the graph's lookups
        self.gate = Gate((topic,), (expected,))  # the contract name: for the lines and the counts
        self.accepted = 0  # writers accepted (0 before the start)
        self.refused = False

    @property
    def expected(self) -> str:
        return self.gate.expected[0]

    def not_ready(self) -> str | None:
        """Why the input cannot accept yet, or None: the expected node's writer is in the graph, every writer is
        named, and the subscription is matched to all of them."""
        writers = graph_publishers(self.node, self.topic)
        if not any(n == self.expected for _, n in writers):
            return f"no publisher on {self.topic} from {self.expected}"
        if any(UNKNOWN in n for _, n in writers):
            return f"waiting for the graph to name every publisher on {self.topic}"
        if self.sub.get_publisher_count() < len(writers):
            return f"matching the publishers of {self.topic}"
        return None

    def accept(self) -> list[str]:
        """At the start: accept the expected node's writer; the lines of the others (unexpected), each counted
        (with no message yet)."""
        others = self.gate.start(0, graph_publishers(self.node, self.topic))
        self.accepted = len(self.gate.allowed[0])
        for name in others:
            self.gate.count(0, name, 0.0, add=False)
        return [self.gate.line(0, name) for name in others]

    def _on(self, data: bytes) -> None:
        if self.refused:
            return
        if self.accepted and self.sub.get_publisher_count() != self.accepted and not self._still_accepted():
            return
        self.handler(data)

    def _still_accepted(self) -> bool:
        """The matched writers changed: fine if they are the accepted ones (one left); else name the newcomer."""
        deadline = time.monotonic() + NAME_WAIT_S
        while True:
            writers = graph_publishers(self.node, self.topic)
            new = [(g, n) for g, n in writers if self.gate.known(0, g) is not None]
            if not new:
                self.accepted = max(1, self.sub.get_publisher_count())
                return True
            named = [(g, n) for g, n in new if UNKNOWN not in n]
            if len(named) == len(new) or time.monotonic() > deadline:
                break
            time.sleep(0.01)
        g, n = (named or new)[0]
        name = self.gate.learn(0, g, None if UNKNOWN in n else n)
        self.gate.count(0, name, 0.0)
        self.refused = True
        self.on_unexpected(f"{self.gate.line(0, name)}: its messages are refused")
        return False

    def drain(self) -> None:
        """What arrived without a callback (the GID input's; nothing here)."""

    def name_unknown(self) -> None:
        """Writers counted before the graph named them get their names (the GID input's; nothing here)."""

    def close(self) -> None:
        """Release what the input holds beyond its subscription (the GID input's)."""


class GidInput(Input):
    """Every message taken with its publisher GID (nodes/integrity.py Taker) from a subscription of a hidden node of
    this process that no executor spins; the node's own subscription on the topic only rings the bell. A message of
    an accepted writer goes to the handler; any other is counted and named, never handled (`unexpected_publishers
    ignore`). Costs a second reader per topic, so it is the plant's opt-in mode."""

    def __init__(self, node, msg_type, topic: str, qos_profile, handler, expected: str, on_unexpected):
        super().__init__(node, msg_type, topic, qos_profile, handler, expected, on_unexpected)
        self.hidden = Node(f"_{node.get_name()}_gate", namespace=node.get_namespace(), context=node.context,
                           start_parameter_services=False, enable_rosout=False)
        self.taken = self.hidden.create_subscription(
            msg_type, self.topic, lambda _m: None, qos_profile, raw=True,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self.taker = Taker(self.taken)
        waits = node.get_parameter("sync").value == "lockstep"  # realtime never waits (the spin's drain takes it)
        self.bell = Bell(self.taker.take, (lambda: wait_taken(self.taker)) if waits else None)
        self.t = lambda: round(getattr(node.loop, "k", 0) * node.dt, 9)

    def not_ready(self) -> str | None:
        reason = super().not_ready()
        if reason is None and self.taken.get_publisher_count() < len(graph_publishers(self.node, self.topic)):
            return f"matching the publishers of {self.topic}"
        return reason

    def _on(self, _data: bytes) -> None:
        for got in self.bell.ring():
            self._taken(*got)

    def drain(self) -> None:
        for got in self.bell.drain():
            self._taken(*got)

    def _taken(self, data: bytes, gid: bytes) -> None:
        name = self.gate.known(0, gid)
        if name is None:
            self.handler(data)
            return
        if not name:  # never seen: look it up in the graph (discovery may lag behind the data)
            name = self.gate.learn(0, gid, next((n for g, n in graph_publishers(self.node, self.topic)
                                                 if g == gid and UNKNOWN not in n), None))
        first = self.gate.count(0, name, self.t())
        self.on_unexpected(self.gate.line(0, name), first)

    def name_unknown(self) -> None:
        for gid, name in list(self.gate.names[0].items()):
            if name.startswith("unknown publisher"):
                found = next((n for g, n in graph_publishers(self.node, self.topic) if g == gid and UNKNOWN not in n),
                             None)
                if found is not None:  # said again under its name: the first warning had only its GID
                    self.gate.rename(0, gid, found)
                    self.on_unexpected(f"{self.gate.line(0, self.gate.names[0][gid])} (first seen as {name})")

    def close(self) -> None:
        self.hidden.destroy_subscription(self.taken)
        self.taker.close()
        self.hidden.destroy_node()
