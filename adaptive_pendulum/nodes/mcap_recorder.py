"""mcap_recorder: records the graph's topics, as they arrive (raw CDR), into a rosbag2 (Jazzy) MCAP bag directory.

Each message's log time is the simulated time of the sample it belongs to (a stamp, or element 0 of a
Float64MultiArray row; /parameter_events: the latest sample time seen), so a bag's analysis is deterministic; the
node's clock is never read (use_sim_time is forced false: no /clock TimeSource on the hot path). Subscriptions
are RELIABLE and KEEP_ALL; chunks go to the file as soon as they are full (or flush_period old), so a killed
recorder leaves every finished chunk readable. The parameters of the graph's nodes are asked for
(ListParameters, GetParameters; retried until answered) and stored as one ParameterEvent per node.

The end: when the plant reports the end of the run (diagnostics), the recorder waits until it holds the last
sample of every topic (the report names them), then closes the bag (stop_at_end) or keeps going. On SIGINT,
SIGTERM or SIGHUP it drains the same way, at most drain_max s, closes, and says what it lacks, if anything.
"""

from __future__ import annotations

import json
import sys
import time
from datetime import datetime

from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from std_msgs.msg import Float64MultiArray

from ..bag import BagError
from ..bag.params import parameter_event
from ..bag.writer import BagWriter, qos_entry
from ..graph import GRAPH, MCAP_RECORDER, PENDULUM_PLANT
from ..wire import cdr, codecs, qos, status
from ..wire import topics as T
from .process import run_node
from .messages import message_class
from .params import ParametrizedNode, StartupError
from .snapshots import Snapshots
from .qos import profile

QUIET_S = 0.1  # after the end report, wall s without a message before closing (the monitors' last rows)
PROGRESS_EVERY = 250  # per-sample messages between two progress reports (about 50 samples)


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
                     durability=name(profile.durability), deadline=dur(profile.deadline),
                     lifespan=dur(profile.lifespan), liveliness=name(profile.liveliness),
                     liveliness_lease_duration=dur(profile.liveliness_lease_duration),
                     avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


class _Stream:
    """One recorded topic: its name, type and channel, and the subscription callback that writes it."""

    __slots__ = ("name", "type", "cid", "clock_like", "per_sample", "callback")

    def __init__(self, recorder: "McapRecorder", name: str, typ: str, clock_like: bool, contract: str = ""):
        self.name, self.type, self.cid, self.clock_like = name, typ, None, clock_like
        self.per_sample = contract.lstrip("/") in T.PER_SAMPLE  # one message per sample (by contract name)
        self.callback = self._callback(recorder)

    def _callback(self, rec: "McapRecorder"):
        """The callback writing this topic's raw messages; log time = the sample time each carries (or the latest).

        The hot path of the recorder: everything is bound once, and the channel is opened at the first message
        (when its publishers' QoS is known)."""
        events = self.type == T.PARAMETER_EVENT_TYPE
        reports = self.type == T.DIAGNOSTIC_TYPE
        per_sample = self.per_sample
        time_of = cdr.sample_time_reader(self.type)
        wall_ns = time.time_ns
        put = None

        def callback(data: bytes) -> None:
            nonlocal put
            if rec.writer.closed:
                return
            try:
                if put is None:
                    self.cid = rec._channel(self.name, self.type)
                    put = rec.writer.mcap.appender(self.cid)
                if events and not rec._note_event(data):
                    return
                if reports and not rec._note_reports(data):
                    return
                t = time_of(data)
                put(rec.latest_time() if t is None else t, data, wall_ns())
            except OSError as exc:  # a full disk
                rec.write_failed(exc)
                return
            if per_sample:
                rec.progress_count += 1
                if rec.progress_count >= PROGRESS_EVERY:
                    rec.report_progress()

        return callback


def _missing_last(rec: "McapRecorder", final: dict) -> list[str]:
    """The last samples the plant's end report names (`last`) that the bag does not hold yet, one line each."""
    out = []
    period = T.dt_ns(float(final["dt"]))
    for topic, k in (final.get("last") or {}).items():
        if k < 0:
            continue
        stream = rec.subs.get(rec.resolve_topic_name(topic)) or next(  # its remapped name, or by contract name
            (s for name, s in rec.subs.items() if name == "/" + topic or name.endswith("/" + topic)), None)
        if stream is None:
            continue  # not recorded
        last = None if stream.cid is None else rec.writer.mcap.last_time(stream.cid)
        if last is None or last < k * period:
            have = "nothing" if last is None else f"up to sample {last // period}"
            out.append(f"{stream.name} sample {k} ({have})")
    return out


class McapRecorder(ParametrizedNode):
    node_key = MCAP_RECORDER

    def __init__(self, **kwargs):
        # Log times come from the messages, never from the node's clock: no /clock TimeSource (its callback costs
        # CPU every clock_every samples) even where the graph's common arguments set use_sim_time.
        overrides = [Parameter("use_sim_time", value=False)] + list(kwargs.pop("parameter_overrides", None) or [])
        super().__init__(parameter_overrides=overrides, **kwargs)

    writer = None

    def setup(self) -> None:
        """configure: a new bag (`output`) and a reader on every topic; one bag per configuration (an experiment of a
        managed graph, #25)."""
        output = self.param("output") or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        try:
            self.writer = BagWriter(output, chunk_size=self.param("chunk_size"), overwrite=self.param("overwrite"),
                                    library="adaptive_pendulum mcap_recorder",
                                    custom_data={"scenario": self.param("scenario"), "source": "graph"})
        except (BagError, OSError) as exc:
            raise StartupError(f"cannot write the bag: {exc}") from None
        self.flush_period = self.param("flush_period")
        self.subs: dict[str, _Stream] = {}
        self.pending_types: dict[str, None] = {}
        remapped = {}
        for name in [t for t in self.param("topics") if t] or T.recorded():
            full = self.resolve_topic_name(name)
            if full != self.resolve_topic_name(name, only_expand=True):
                remapped[name.lstrip("/")] = full  # recorded under its remapped name; analyze reads it back so
            typ = T.type_of(name)
            if typ is None:
                self.pending_types[name] = None  # subscribed once the graph shows its type
            else:
                self._subscribe(name, typ)
        if remapped:
            self.writer.custom_data["topics"] = json.dumps(remapped)
        self.snapshots = Snapshots(self, {n for n in self.param("nodes") if n} or set(GRAPH))
        self.final: dict | None = None  # the plant's end-of-run report values
        self.stopping_since: float | None = None
        self.ready_reported = False
        self.closed_summary: str | None = None
        self.progress_pub = self.create_publisher(Float64MultiArray, T.PROGRESS, profile(qos.DATA))
        self.progress_out = codecs.Progress(self.get_name())
        self.progress_count, self.progress_sent = 0, -1
        self.foreign: dict[str, int] = {}  # node -> reports of another run, not recorded
        self.create_timer(0.25, self._housekeeping)
        self.get_logger().info(f"recording {len(self.subs)} topics to {self.writer.dir}"
                               + (f" (waiting for the types of {', '.join(self.pending_types)})"
                                  if self.pending_types else ""))

    # --- subscriptions -----------------------------------------------------------------------------------
    def _subscribe(self, name: str, typ: str) -> None:
        """A member's reader (RELIABLE, KEEP_ALL); TRANSIENT_LOCAL where every publisher up now offers it (or the
        contract latches)."""
        full = self.resolve_topic_name(name)
        offers = self.get_publishers_info_by_topic(full)
        latched_by_contract = full.endswith("/" + T.DESIRED) or full.endswith("/" + T.DIAGNOSTICS)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in offers) if offers\
            else latched_by_contract
        member = profile({**qos.MEMBER, "durability": "transient_local" if latched else "volatile"})
        stream = _Stream(self, full, typ, contract=name, clock_like=typ not in (T.PARAMETER_EVENT_TYPE,
                                                                                  T.DIAGNOSTIC_TYPE)
                         and not full.endswith("/" + T.DESIRED))
        self.subs[full] = stream
        self.create_subscription(message_class(typ), full, stream.callback, member, raw=True)

    def report_progress(self) -> None:
        """recorder/progress: every per-sample topic recorded through the oldest of their last samples (the plant
        runs at most wire/qos.py MEMBER_WINDOW samples ahead of it)."""
        self.progress_count = 0
        mcap = self.writer.mcap
        lasts = [None if s.cid is None else mcap.last_time(s.cid) for s in self.subs.values()
                 if s.per_sample]
        if not lasts or any(t is None for t in lasts):
            return
        through = min(lasts)
        if through > self.progress_sent:
            self.progress_sent = through
            self.progress_pub.publish(self.progress_out.encode(through))

    def latest_time(self) -> int:
        """The newest sample time of the clock-like streams: the log time of messages that carry none."""
        times = [self.writer.mcap.last_time(s.cid) for s in self.subs.values() if s.clock_like and s.cid is not None]
        return max([0] + [t for t in times if t is not None])

    def message_count(self) -> int:
        return self.writer.mcap.message_count

    def _note_event(self, data: bytes) -> bool:
        """Whether to record a parameter event: not of a hidden node (`/_ros2cli_28391`, the temporary node of a
        `ros2 param` call: its parameters are not the run's, #20). A set that lands while a node's snapshot is
        being asked for: its value wins over the reply's."""
        event = cdr.decode(T.PARAMETER_EVENT_TYPE, data)
        if event.node.rstrip("/").rsplit("/", 1)[-1].startswith("_"):
            return False
        self.snapshots.note(event)
        return True

    def _note_reports(self, data: bytes) -> bool:
        """Whether to record a diagnostics message: never another run's (its `run` id, #19; counted by node, not this
        graph's own earlier runs). The plant's end-of-run report says what the bag must hold before it closes."""
        got = status.decode(data)
        other = [r for r in got if self.run_id and r.values.get("run") not in (None, self.run_id)]
        if other:
            for r in other:
                if r.values.get("run") not in self.earlier_runs:
                    self.foreign[r.node] = self.foreign.get(r.node, 0) + 1
            return False
        for r in got:
            if r.kind == status.RUN and r.values.get("state") in status.FINAL and r.node == PENDULUM_PLANT:
                self.final = r.values
                self.get_logger().info(f"the run ended ({r.values['state']}); closing once every last sample is in")
        return True

    def _channel(self, full: str, typ: str) -> int:
        offered = [_qos_of(i.qos_profile) for i in self.get_publishers_info_by_topic(full)]
        return self.writer.add_topic(full, typ, offered)

    # --- periodic work: partial chunks, late topic types, parameter snapshots ---------------------------
    def _housekeeping(self) -> None:
        """Every 0.25 s; a chunk is written once housekeeping has seen it open for flush_period."""
        if self.writer.closed:
            return
        now = time.monotonic()
        try:
            self.writer.flush_stale(now, self.flush_period)
        except OSError as exc:  # a full disk
            self.write_failed(exc)
            return
        if self.pending_types:
            known = dict(self.get_topic_names_and_types())
            for name in list(self.pending_types):
                full = self.resolve_topic_name(name)
                if known.get(full):
                    del self.pending_types[name]
                    self._subscribe(name, known[full][0])
        self.snapshots.poll(now)
        self.report_progress()
        self._report_ready()
        if self.final is not None and self.param("stop_at_end") and self.stopping_since is None and not self.lacks():
            self.request_stop("the run ended")

    def _report_ready(self) -> None:
        """Ready (status.READY) once the per-sample topics' readers have matched their writers and every graph node's
        parameters are stored: the plant sends sample 0 only then (a reader that matches after a sample was sent
        never gets it, and a service call may take many tries across a lossy link)."""
        if self.ready_reported or self.snapshots.wanted:
            return
        streams = [s for s in self.subs.values() if s.per_sample]
        subs = {sub.topic_name: sub for sub in self.subscriptions}
        if streams and all(subs[s.name].get_publisher_count() >= 1 for s in streams if s.name in subs):
            self.ready_reported = True
            self.report(status.READY, status.OK, "ready", {"topics": [s.name for s in streams], "progress": True})

    def store_parameters(self, fqn: str, values: dict) -> None:
        """One node's parameters (a snapshot, nodes/snapshots.py) as a ParameterEvent in the bag."""
        event = parameter_event(fqn, {k: v for k, v in values.items() if v is not None}, new=True,
                                stamp_ns=self.latest_time())
        self._events_stream().callback(cdr.encode(T.PARAMETER_EVENT_TYPE, event))
        self.get_logger().info(f"parameters of {fqn}: {len(values)} stored")

    def _events_stream(self) -> _Stream:
        """/parameter_events' stream (also when that topic is not recorded live)."""
        full = self.resolve_topic_name(T.PARAMETER_EVENTS)
        if full not in self.subs:
            self.subs[full] = _Stream(self, full, T.PARAMETER_EVENT_TYPE, False)
        return self.subs[full]

    # --- the end ----------------------------------------------------------------------------------------
    def lacks(self) -> list[str]:
        """What the bag does not hold yet of the run's end: each topic's last sample, the parameter snapshots."""
        ns = self.get_namespace().rstrip("/")
        up = {f"{n_ns.rstrip('/')}/{n}" for n, n_ns in self.get_node_names_and_namespaces()}
        out = [f"the parameters of {n}" for n in sorted(self.snapshots.wanted) if f"{ns}/{n}" in up]  # those up
        return out if self.final is None else out + _missing_last(self, self.final)

    stopping_since: float | None = None

    def request_stop(self, reason: str) -> None:
        if self.writer is not None and self.stopping_since is None:
            self.stopping_since = time.monotonic()
            self.last_rx = (self.message_count(), time.monotonic())

    def finishing(self) -> bool:
        """Draining: until every last sample is in (the run ended) and nothing arrived for QUIET_S, or nothing
        arrived for drain_idle; then close."""
        if self.writer is None or self.writer.closed or self.stopping_since is None:
            return False
        now = time.monotonic()
        count = self.message_count()
        if count != self.last_rx[0]:
            self.last_rx = (count, now)
        lacks = self.lacks()
        idle = now - self.last_rx[1] >= self.param("drain_idle")
        # after the end report: the topics it does not list (the monitors, at their own rates) may still have
        # messages in flight, so also until nothing arrived for QUIET_S
        quiet = now - self.last_rx[1] >= QUIET_S
        if (not lacks and ((self.final is not None and quiet) or idle))\
                or now - self.stopping_since >= self.param("drain_max"):
            self.close(lacks)
            return False
        return True

    def poll(self) -> None:
        if self.stopping_since is not None:
            self.finishing()  # closes the bag once drained, also when the recorder stopped itself (stop_at_end)

    def done(self) -> bool:
        """The bag is closed (end_with_run; else it waits for its manager's next step)."""
        return (self.writer is not None and self.writer.closed and self.param("end_with_run")) or super().done()

    def close(self, lacks: list[str] | None = None) -> dict | None:
        if self.writer is None:
            return None
        if self.writer.closed:
            return self.writer.metadata()
        lacks = self.lacks() if lacks is None else lacks
        if self.foreign:
            self.writer.custom_data["other_runs_reports"] = json.dumps(self.foreign)
            self.get_logger().warning(f"did not record the reports of another run: {self.foreign}")
        if lacks:
            self.writer.custom_data["lacks"] = "; ".join(lacks)
            self.get_logger().warning(f"closing the bag without {'; '.join(lacks)}")
        try:
            meta = self.writer.close()
        except OSError as exc:  # a full disk
            self.write_failed(exc)
            return {}
        self.closed_summary = self.summary()
        print(self.closed_summary, flush=True)
        self.report(status.BAG, status.WARN if lacks else status.OK, self.closed_summary,
                    {"path": str(self.writer.dir), "messages": self.message_count(), "lacks": lacks})
        return meta

    def write_failed(self, exc: OSError) -> None:
        """A write refused (a full disk): keep the bag's complete chunks and no metadata.yaml, say so in one line and
        end with exit code 2 (bad input: the output), not a traceback."""
        if not self.writer.closed:
            self.fail(f"cannot write the bag {self.writer.dir}: {exc.strerror or exc}; {self.writer.abandon()}",
                      code=2)

    def summary(self) -> str:
        counts = self.writer.mcap.counts
        per = {name: counts.get(s.cid, 0) for name, s in self.subs.items()}
        per = ", ".join(f"{k} {v}" for k, v in per.items())
        return f"mcap_recorder: wrote {sum(counts.values())} messages to {self.writer.dir} ({per})"

    def teardown(self) -> None:
        """cleanup (and the end of the process): the bag closed."""
        self.close()


def main(args=None) -> int:
    return run_node(McapRecorder, args, prog=MCAP_RECORDER)


if __name__ == "__main__":
    sys.exit(main())
