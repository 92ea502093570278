"""What the controllers share: driven by the plant's samples (joint_states at t_k plus the desired sample k).

A controller computes sample k once it holds joint_states k and the desired sample k (and whatever ready(k)
asks for), and publishes its torque contribution stamped t_k. Before sample 0 it reports `ready` on diagnostics
once its readers have matched the plant's and the generator's writers and its writers are matched to every reader
the graph shows, the wait_for_nodes (the recorder) among them; the plant sends sample 0 only after every
contributor is ready. (A writer matched on its side only is not enough: across a lossy link discovery takes its
time, and a reader that matches after a sample was sent never asks for it.)
"""

from __future__ import annotations

from collections import deque

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.sync.gate import expected_name
from ..graph import PENDULUM_PLANT, TRAJECTORY_GENERATOR
from ..wire import codecs, qos, status
from ..wire.topics import DESIRED, JOINT_STATES
from .follow import EndWithPlant
from .inputs import Input
from .params import ParametrizedNode
from .qos import profile


class DesiredBuffer:
    """Desired samples received in blocks, by sample index; old blocks are dropped as the run advances."""

    def __init__(self, codec: codecs.Desired):
        self.codec = codec
        self.blocks: deque[tuple[int, np.ndarray]] = deque()

    def add(self, data: bytes) -> None:
        self.blocks.append(self.codec.decode(data))

    def get(self, k: int) -> np.ndarray | None:
        while self.blocks and self.blocks[0][0] + len(self.blocks[0][1]) <= k:
            self.blocks.popleft()
        for k0, rows in self.blocks:
            if k0 <= k < k0 + len(rows):
                return rows[k - k0]
        return None


class SampleController(ParametrizedNode):
    """Subclasses implement compute(k, d, x) and may refine ready(k); warm_up() runs before any subscription."""

    def setup(self) -> None:
        self.dt = self.param("dt")
        self.states = codecs.JointStates(self.dt)
        self.period_ns = self.states.period_ns
        self.desired = DesiredBuffer(codecs.Desired(self.dt))
        self.efforts = codecs.Effort(self.dt)
        self.waiting: deque[tuple[int, np.ndarray]] = deque()
        self.started = False
        self.wait_for = [n for n in self.param("wait_for_nodes") if n]
        self.warm_up()
        self.follow = EndWithPlant(self)
        self.inputs = [self.input(Float64MultiArray, DESIRED, self.on_desired, TRAJECTORY_GENERATOR,
                                  qos.DESIRED_READER),
                       self.input(JointState, JOINT_STATES, self.on_state, PENDULUM_PLANT)]

    def input(self, msg_type, topic: str, handler, publisher: str, q: dict = qos.MEMBER) -> Input:
        """A subscription accepting only `publisher`'s messages (nodes/inputs.py); another writer stops the node."""
        return Input(self, msg_type, topic, profile(q), handler, expected_name(publisher, self.get_namespace()),
                     self.refuse)

    def refuse(self, line: str) -> None:
        self.report(status.INPUT, status.ERROR, line, {"line": line})
        self.fail(f"{line}; stopping (another experiment or a replay in this namespace?)")

    def warm_up(self) -> None:
        """Compile (or load) every kernel this node may run, so that no sample waits on a compiler."""

    def on_desired(self, data: bytes) -> None:
        self.desired.add(data)
        self.drain()

    def on_state(self, data: bytes) -> None:
        """joint_states arrive raw: the CDR fields are read without building a message (hot path)."""
        self.waiting.append(self.states.decode(data))
        self.drain()

    def _publishers_matched(self) -> bool:
        """Before sample 0: the wait_for_nodes subscribe to each of our topics, and every subscriber that discovery
        has shown is matched to our publishers (none misses the first messages)."""
        for pub in self.publishers:
            topic = pub.topic_name
            if topic.endswith(("/rosout", "/parameter_events", "/diagnostics")):
                continue
            subs = self.get_subscriptions_info_by_topic(topic)
            if any(n not in {i.node_name for i in subs} for n in self.wait_for):
                return False
            if pub.get_subscription_count() < len(subs):
                return False
        return True

    def starting(self) -> str | None:
        """What else this controller waits for before sample 0 (None: nothing)."""
        return None

    def poll(self) -> None:
        if not self.started and not any(i.not_ready() for i in self.inputs) and self._publishers_matched() \
                and self.starting() is None:
            for i in self.inputs:
                for line in i.accept():
                    self.refuse(line)
            self.started = self.error is None
            if self.started:
                self.report(status.READY, status.OK, "ready", {"inputs": [i.topic for i in self.inputs]})
        if self.waiting:
            self.drain()

    def drain(self) -> None:
        if not self.started:
            return  # samples wait until this node is ready (the plant sends none before, but a test may)
        while self.waiting:
            k, x = self.waiting[0]
            d = self.desired.get(k)
            if d is None or not self.ready(k):
                return
            self.waiting.popleft()
            self.report_stamp_ns = k * self.period_ns
            self.compute(k, d, x)

    def ready(self, k: int) -> bool:
        """Whether sample k can be computed now (Craig waits for the acceleration of sample k-1)."""
        return True

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        raise NotImplementedError
