"""bag_player: republishes a bag's topics with their recorded timing, so other tools see a live run.

Messages go out raw (the recorded CDR) in log-time order (file order among equal times), each publisher with the
reliability and durability its recording offered. The schedule is the log time (the simulated time) over `rate`
(0: as fast as possible). /clock is replayed from the bag; a bag without /clock (or a selection without it) gets
one synthesised from the log times when `clock` is true. `start_offset` skips the first simulated seconds, `loop`
starts over at the end. Exits 0 when done, or on SIGINT/SIGTERM/SIGHUP.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag import BagError
from ..bag.reader import Bag
from ..graph import BAG_PLAYER, GRAPH
from ..wire import cdr
from .process import run_node
from .messages import message_class
from .params import ParametrizedNode

CLOCK = "/clock"
DISCOVERY_S = 0.5  # before the first message: how long discovery may take to show a live graph


def player_qos(offered: list[dict]) -> QoSProfile:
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


class BagPlayer(ParametrizedNode):
    node_key = BAG_PLAYER

    def setup(self) -> None:
        path = self.param("bag")
        if not path:
            raise BagError("parameter bag is empty: give the bag to play (-p bag:=DIR)")
        wanted = [t for t in self.param("topics") if t]
        self.bag = Bag(path, wanted or None)
        names = [n for n, t in self.bag.topics.items() if t.count and (not wanted or n in wanted or
                                                                         any(n.endswith("/" + w) for w in wanted))]
        if wanted and not names:
            raise BagError(f"{path}: none of the topics {', '.join(wanted)} has messages "
                           f"(recorded: {', '.join(sorted(self.bag.types))})")
        self.pubs = {n: self.create_publisher(message_class(self.bag.topics[n].type), n,
                                              player_qos(self.bag.offered_qos(n)))
                     for n in names}
        self.clock_pub = None
        if CLOCK not in self.pubs and self.param("clock"):
            from rosgraph_msgs.msg import Clock
            self.clock_pub = self.create_publisher(Clock, CLOCK, 10)
        # one schedule for all topics: (log time, file ordinal) order
        log = np.concatenate([self.bag.topics[n].log_ns for n in names]) if names else np.zeros(0, np.int64)
        seq = np.concatenate([self.bag.topics[n].seq for n in names]) if names else np.zeros(0, np.int64)
        self.topic_of = (np.concatenate([np.full(self.bag.topics[n].count, i) for i, n in enumerate(names)])
                         if names else seq)
        self.index_in = np.concatenate([np.arange(self.bag.topics[n].count) for n in names]) if names else seq
        self.order = np.lexsort((seq, log))
        self.log = log
        self.names = names
        self.bounds = {}
        for n in names:
            t = self.bag.topics[n]
            ends = np.cumsum(t.sizes)
            self.bounds[n] = (ends - t.sizes, ends)
        self.published = {n: 0 for n in names}
        self.stopped = False
        self.finished = False
        self._schedule = None

    def request_stop(self, reason: str) -> None:
        self.stopped = True

    def done(self) -> bool:
        return self.finished or super().done()

    def poll(self) -> None:
        """Play in slices between spins, so that a signal stops the player at once."""
        if self.finished:
            return
        if self._schedule is None:
            self._schedule = self._play()
        try:
            next(self._schedule)
        except StopIteration:
            for p in self.pubs.values():
                p.wait_for_all_acked(Duration(seconds=5))
            print(self.summary(), flush=True)
            self.finished = True

    def _wait_for_subscribers(self):
        want = self.param("wait_for_subscribers")
        need = {n: want for n in self.pubs}
        for name in (t for t in self.param("wait_for_topics") if t):
            full = self.resolve_topic_name(name)
            if full in need:
                need[full] = max(need[full], 1)
        pubs = dict(self.pubs)
        if self.clock_pub is not None:  # the synthesised /clock too: its first stamp must not go out unheard
            pubs[CLOCK], need[CLOCK] = self.clock_pub, want
        deadline = time.monotonic() + 10.0
        while any(need.values()) and time.monotonic() < deadline:
            if all(pubs[n].get_subscription_count() >= k for n, k in need.items()):
                time.sleep(0.3)  # let matching settle on the data plane
                return
            yield

    def _live_graph(self) -> list[str]:
        """The experiment nodes (not recorders or viewers) that read a topic this player would publish: a replay
        into them would feed a live run another run's samples (#19)."""
        found = set()
        for name in list(self.pubs) + ([CLOCK] if self.clock_pub is not None else []):
            for i in self.get_subscriptions_info_by_topic(name):
                if i.node_name in GRAPH:
                    found.add(f"{i.node_namespace.rstrip('/')}/{i.node_name} ({name})")
        return sorted(found)

    def _play(self):
        t0 = time.monotonic()
        while time.monotonic() - t0 < DISCOVERY_S:  # let discovery show a live graph before the first message
            yield
        live = self._live_graph()
        if live:
            self.fail(f"a live experiment reads these topics: {', '.join(live)}; replaying into it would feed it "
                      "another run's samples: replay into another namespace (--ros-args -r __ns:=/replay) or "
                      "ROS_DOMAIN_ID", code=2)
            return
        yield from self._wait_for_subscribers()
        rate = self.param("rate")
        offset_ns = int(round(self.param("start_offset") * 1e9))
        order = self.order
        if order.size == 0:
            return
        t0_log = int(self.log[order[0]]) + offset_ns
        order = order[self.log[order] >= t0_log]
        while True:
            wall0 = time.monotonic()
            last_clock = None
            slice_end = time.monotonic() + 0.05
            for j in order.tolist():
                if self.stopped:
                    return
                log = int(self.log[j])
                if rate > 0:
                    ahead = (log - t0_log) / rate * 1e-9 - (time.monotonic() - wall0)
                    if ahead > 0:
                        time.sleep(min(ahead, 0.05))
                        while (log - t0_log) / rate * 1e-9 > time.monotonic() - wall0:
                            yield
                            if self.stopped:
                                return
                name = self.names[self.topic_of[j]]
                a, b = self.bounds[name]
                i = self.index_in[j]
                if self.clock_pub is not None and log != last_clock:
                    self.clock_pub.publish(cdr.clock_bytes(log))
                    last_clock = log
                self.pubs[name].publish(self.bag.topics[name].blob[a[i]:b[i]])
                self.published[name] += 1
                if time.monotonic() > slice_end:
                    yield
                    slice_end = time.monotonic() + 0.05
            if not self.param("loop"):
                return

    def summary(self) -> str:
        per = ", ".join(f"{k} {v}" for k, v in self.published.items())
        return f"bag_player: published {sum(self.published.values())} messages ({per})"


def replay(bag: str, *, rate: float = 1.0, topics=None, start_offset: float = 0.0, loop: bool = False,
           wait_for_subscribers: int = 0, wait_for_topics=()) -> int:
    """`adaptive-pendulum replay`: the player node in this process."""
    args = [BAG_PLAYER, "--ros-args", "-p", f"bag:={bag}", "-p", f"rate:={float(rate)}", "-p",
            f"start_offset:={float(start_offset)}", "-p", f"loop:={'true' if loop else 'false'}",
            "-p", f"wait_for_subscribers:={int(wait_for_subscribers)}"]
    if wait_for_topics:
        args += ["-p", "wait_for_topics:=[" + ",".join(f'"{t}"' for t in wait_for_topics) + "]"]
    if topics:
        args += ["-p", "topics:=[" + ",".join(f'"{t}"' for t in topics) + "]"]
    return run_node(BagPlayer, args, prog="adaptive-pendulum replay", exit_process=False)


def main(args=None) -> int:
    return run_node(BagPlayer, args, prog=BAG_PLAYER)


if __name__ == "__main__":
    sys.exit(main())
