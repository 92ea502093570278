"""bag_player: republishes a bag's topics with their recorded timing, so other tools see a live run.

Messages go out raw (the recorded CDR) in log-time order (file order among equal times), each publisher with
the reliability and durability its recording offered. The schedule is the log time (the simulated time) over
`rate` (0: as fast as possible). /clock is replayed from the bag; a bag without /clock (or a selection
without it) gets one synthesised from the log times when `clock` is true. `start_offset` skips the first
simulated seconds, `loop` starts over at the end. Exits 0 when done (or on SIGINT/SIGTERM).
"""

from __future__ import annotations

import importlib
import signal
import sys
import time

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ..bag import BagError
from ..bag.reader import Bag
from .common import init_or_exit, shutdown

CLOCK = "/clock"


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed, cannot publish it") from None


def _qos(offered: list[dict]) -> QoSProfile:
    """Reliable unless a recorded publisher was best effort; transient local if every one was. A reliable volatile
    stream is KEEP_ALL: played as fast as possible, a KEEP_LAST history would overwrite samples a slow subscriber
    has not acknowledged yet (a replay into a recorder once lost messages so)."""
    best_effort = any(q.get("reliability") == "best_effort" for q in offered)
    latched = bool(offered) and all(q.get("durability") == "transient_local" for q in offered)
    depth = max([int(q.get("depth") or 0) for q in offered] + [1000])
    keep_all = not best_effort and not latched
    return QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST, depth=depth)


class BagPlayer(Node):
    def __init__(self, **kwargs):
        super().__init__("bag_player", **kwargs)
        d = ParameterDescriptor
        self.declare_parameter("bag", "", d(description="Bag directory or .mcap file to play", read_only=True))
        self.declare_parameter("rate", 1.0, d(description="Speed factor over the recorded (simulated) time; 0 = as fast "
                                              "as possible", floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e6)]))
        self.declare_parameter("topics", [""], d(description="Topics to play (empty: all)", read_only=True))
        self.declare_parameter("start_offset", 0.0, d(description="Skip the first this many recorded seconds",
                                                      floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)]))
        self.declare_parameter("loop", False, d(description="Start over at the end"))
        self.declare_parameter("clock", True, d(description="Publish /clock from the log times when the bag's /clock "
                                                "is not played"))
        self.declare_parameter("wait_for_subscribers", 0, d(
            description="Before the first message, wait until every topic has this many subscribers (10 s at most)",
            integer_range=[IntegerRange(from_value=0, to_value=1000)]))
        path = self.get_parameter("bag").value
        if not path:
            raise BagError("parameter bag is empty: give the bag to play (-p bag:=DIR)")
        wanted = [t for t in self.get_parameter("topics").value if t]
        self.bag = Bag(path, wanted or None, quiet=True)
        names = [n for n, t in self.bag.topics.items() if t.count and (not wanted or n in wanted or
                                                                         any(n.endswith("/" + w) for w in wanted))]
        if wanted and not names:
            raise BagError(f"{path}: none of the topics {', '.join(wanted)} has messages "
                           f"(recorded: {', '.join(sorted(self.bag.types))})")
        self.pubs = {n: self.create_publisher(_msg_class(self.bag.topics[n].type), n, _qos(self.bag.offered_qos(n)))
                     for n in names}
        self.clock_pub = None
        if CLOCK not in self.pubs and self.get_parameter("clock").value:
            from rosgraph_msgs.msg import Clock
            self.clock_pub = self.create_publisher(Clock, CLOCK, 10)
        # one schedule for all topics: (log time, file ordinal) order
        log = np.concatenate([self.bag.topics[n].log_ns for n in names])
        seq = np.concatenate([self.bag.topics[n].seq for n in names])
        self.topic_of = np.concatenate([np.full(self.bag.topics[n].count, i) for i, n in enumerate(names)])
        self.index_in = np.concatenate([np.arange(self.bag.topics[n].count) for n in names])
        self.order = np.lexsort((seq, log))
        self.log = log
        self.names = names
        self.bounds = {}
        for n in names:
            t = self.bag.topics[n]
            ends = np.cumsum(t.sizes)
            self.bounds[n] = (ends - t.sizes, ends)
        self.published = {n: 0 for n in names}

    def wait_for_subscribers(self, stop) -> None:
        want = self.get_parameter("wait_for_subscribers").value
        deadline = time.monotonic() + 10.0
        while want and not stop() and time.monotonic() < deadline:
            if all(p.get_subscription_count() >= want for p in self.pubs.values()):
                time.sleep(0.3)  # let matching settle on the data plane
                return
            rclpy.spin_once(self, timeout_sec=0.05)

    def play(self, stop) -> None:
        rate = self.get_parameter("rate").value
        offset_ns = int(round(self.get_parameter("start_offset").value * 1e9))
        order = self.order
        if order.size == 0:
            return
        t0_log = int(self.log[order[0]]) + offset_ns
        order = order[self.log[order] >= t0_log]
        from rosgraph_msgs.msg import Clock
        from builtin_interfaces.msg import Time
        while True:
            wall0 = time.monotonic()
            last_clock = None
            for j in order.tolist():
                if stop():
                    return
                log = int(self.log[j])
                if rate > 0:
                    ahead = (log - t0_log) / rate * 1e-9 - (time.monotonic() - wall0)
                    if ahead > 0:
                        time.sleep(ahead)
                name = self.names[self.topic_of[j]]
                a, b = self.bounds[name]
                i = self.index_in[j]
                if self.clock_pub is not None and log != last_clock:
                    self.clock_pub.publish(Clock(clock=Time(sec=log // 1_000_000_000, nanosec=log % 1_000_000_000)))
                    last_clock = log
                self.pubs[name].publish(self.bag.topics[name].blob[a[i]:b[i]])
                self.published[name] += 1
            if not self.get_parameter("loop").value:
                return

    def summary(self) -> str:
        per = ", ".join(f"{k} {v}" for k, v in self.published.items())
        return f"bag_player: published {sum(self.published.values())} messages ({per})"


def replay(bag: str, *, rate: float = 1.0, topics=None, start_offset: float = 0.0, loop: bool = False,
           wait_for_subscribers: int = 0) -> int:
    """`adaptive-pendulum replay`: the player node in this process."""
    args = ["bag_player", "--ros-args", "-p", f"bag:={bag}", "-p", f"rate:={float(rate)}", "-p",
            f"start_offset:={float(start_offset)}", "-p", f"loop:={'true' if loop else 'false'}",
            "-p", f"wait_for_subscribers:={int(wait_for_subscribers)}"]
    if topics:
        args += ["-p", "topics:=[" + ",".join(f'"{t}"' for t in topics) + "]"]
    return main(args, prog="adaptive-pendulum replay")


def main(args=None, prog: str = "bag_player") -> int:
    failed = init_or_exit(args if args is not None else sys.argv, prog, signal_handler_options=SignalHandlerOptions.NO)
    if failed is not None:
        return failed
    stopped = {"now": False}
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stopped.update(now=True))
    node = None
    code = 0
    try:
        node = BagPlayer()
        stop = lambda: stopped["now"]  # noqa: E731
        node.wait_for_subscribers(stop)
        node.play(stop)
        from rclpy.duration import Duration
        for p in node.pubs.values():
            p.wait_for_all_acked(Duration(seconds=5))
        print(node.summary(), flush=True)
    except BagError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = 2
    except rclpy.exceptions.ParameterException as exc:
        print(f"{prog}: error: bad parameter: {exc}", file=sys.stderr)
        code = 2
    finally:
        shutdown([node] if node is not None else [])
    return code


if __name__ == "__main__":
    sys.exit(main())
