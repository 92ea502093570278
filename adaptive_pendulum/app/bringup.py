"""`adaptive-pendulum run`: the graph of Fig. 1 / Fig. 2 as separate OS processes (or one, --composed).

Starts the recorder (unless --no-record), the four nodes, shows the plant's progress (its reports on diagnostics,
read as data), and stops every process in order: the plant first (the clock master: no sample after it), then
the controllers and the trajectory generator, the recorder last (it drains until the bag holds the last sample
of every topic, then closes it). SIGINT, SIGTERM and SIGHUP stop the run that way within a few seconds and end
with 128 + the signal; a node that dies stops the run and is named. Writes DIR/metrics.json (from the bag: for
the part that ran, with `stopped_early` when it ended early) and DIR/run_stats.json (how the run ended, held
torques, unexpected publishers (#12), refused parameter sets, and per process: exit code, CPU seconds, peak RSS).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import uuid
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..core.params import build as config
from ..core.params.table import BY_NAME
from ..core.errors import BadInput
from ..core.params.scenario import Scenario
from ..graph import CONTROLLERS, GRAPH, LIVE_VIEW, MCAP_RECORDER, PENDULUM_PLANT, RUN_BRINGUP, module
from ..deploy.middleware import check_profiles
from ..core.sync.timing import REALTIME_MIN_DT
from ..wire import status
from ..bag import BagError
from ..bag.analysis import metrics_from_bag
from ..bag.reader import Bag
from ..deploy import security
from ..deploy.security import enclave_args
from ..deploy.security import environment
from ..wire import qos
from ..wire.topics import DIAGNOSTICS
from .output import bag_kept, error_line, write_all
from .report import table
from ..nodes.qos import profile

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
WATCHER = RUN_BRINGUP  # this process's node reading the reports; the plant waits for it (wait_for_nodes)
STOP_S = 5.0  # every process gone within this after a signal
DRAIN_MAX_S = BY_NAME["drain_max"].default  # the recorder's own bound on waiting for the last samples
ACK_WAIT_S = 12.0  # a node's own bound on waiting for its readers' acknowledgements is 10 s (nodes/params.py)
CLAIM_WAIT_S = 0.5  # before any process: how long discovery may take to show another run's claim or graph nodes


def claim_line(c: dict, namespace: str | None) -> str:
    started = time.strftime("%H:%M:%S", time.localtime(int(c.get("started_ns", 0)) / 1e9))
    return (f"another experiment is running in namespace {namespace or '/'}: run {c.get('run')} (adaptive-pendulum "
            f"run, pid {c.get('pid')} on {c.get('host')}, started {started}); give --namespace, or another "
            "ROS_DOMAIN_ID")

@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    returncode: int | None = None
    cpu_s: float = 0.0
    peak_rss_mb: float = 0.0
    lines: list[str] = field(default_factory=list)

    @property
    def alive(self) -> bool:
        return self.returncode is None

    def how(self) -> str:
        c = self.returncode
        return f"killed by {signal.Signals(-c).name}" if c is not None and c < 0 else f"exit code {c}"

    def signal(self, sig: int) -> None:
        if self.alive:
            try:
                self.popen.send_signal(sig)
            except ProcessLookupError:
                pass


def ros_args(sc: Scenario, namespace: str | None, extra: list[str] | None = None) -> list[str]:
    args = ["--ros-args", "--params-file", str(sc.path), "-p", "use_sim_time:=true"]
    for k, v in sc.ros_overrides().items():
        args += ["-p", f"{k}:={json.dumps(v) if isinstance(v, list) else v}"]
    if namespace:
        args += ["-r", f"__ns:={namespace}", "-r", "/clock:=clock"]
    return args + (extra or [])


def _pump(proc: Proc, echo) -> None:
    for raw in proc.popen.stdout:
        line = raw.rstrip("\n")
        proc.lines.append(line)
        del proc.lines[:-200]
        echo(proc.name, line)


def _reap(proc: Proc, timeout: float) -> None:
    """Wait for one child with wait4, so its own CPU time and peak RSS are known."""
    deadline = time.monotonic() + timeout
    while proc.returncode is None:
        try:
            pid, wstatus, ru = os.wait4(proc.popen.pid, os.WNOHANG)
        except ChildProcessError:
            proc.returncode = proc.popen.returncode if proc.popen.returncode is not None else -9
            return
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(wstatus)
            proc.popen.returncode = proc.returncode
            proc.cpu_s = ru.ru_utime + ru.ru_stime
            proc.peak_rss_mb = ru.ru_maxrss / 1024.0
            return
        if time.monotonic() > deadline:
            return
        time.sleep(0.02)


class ReportWatcher:
    """An rclpy node in this process reading the graph's reports on diagnostics (TRANSIENT_LOCAL: none is missed).

    Only this run's reports count (their `run` id); another run's are counted by node and dropped. At once it
    claims the namespace (a `claim` report: run id, pid, host, start time), so that a second `run` there refuses to
    start, naming this one (#19)."""

    def __init__(self, namespace: str | None, run_id: str, ros_args: list[str] | None = None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions


        self.rclpy = rclpy
        self.context = rclpy.Context()
        # an explicit argument list: given None, rclpy would read this process's own command line (`-p NAME:=VALUE`
        # looks to rcl like a deprecated remap rule, and is applied as one)
        rclpy.init(args=[WATCHER, "--ros-args", *(ros_args or [])], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(WATCHER, namespace=namespace or "/", context=self.context,
                         enable_rosout=False, start_parameter_services=False)
        self.run_id = run_id
        self.started_ns = time.time_ns()
        self.reports: list[status.Report] = []
        self.new: list[status.Report] = []
        self.claims: dict[str, dict] = {}  # run id -> the claim of another run in this namespace
        self.foreign: dict[str, int] = {}  # node -> reports of other runs, dropped
        self.lock = threading.Lock()
        self.sub = self.node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on, profile(qos.STATUS))
        self.pub = self.node.create_publisher(DiagnosticArray, DIAGNOSTICS, profile(qos.STATUS))
        self.ready_sent = False
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        self._publish(status.CLAIM, "claim", {"run": run_id, "pid": os.getpid(), "host": socket.gethostname(),
                                              "started_ns": self.started_ns})

    def _publish(self, kind: str, message: str, values: dict) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        r = status.Report(WATCHER, kind, status.OK, message, values)
        self.pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name=f"{self.node.get_fully_qualified_name()}: {kind}", message=message,
            values=[KeyValue(key=kv["key"], value=kv["value"]) for kv in r.key_values()])]))

    def _on(self, msg) -> None:
        got = status.reports_of(msg)
        with self.lock:
            for r in got:
                run = r.values.get("run")
                if r.kind == status.CLAIM and run != self.run_id:
                    self.claims[str(run)] = r.values
                elif run is not None and run != self.run_id:
                    self.foreign[r.node] = self.foreign.get(r.node, 0) + 1
                else:
                    self.reports.append(r)
                    self.new.append(r)

    def rival(self) -> dict | None:
        """The claim of an older run in this namespace (this one must give way), or None."""
        with self.lock:
            older = [c for run, c in self.claims.items()
                     if (int(c.get("started_ns", 0)), run) < (self.started_ns, self.run_id)]
        return min(older, key=lambda c: int(c.get("started_ns", 0))) if older else None

    def running_nodes(self) -> list[str]:
        """Graph nodes already up in this namespace (started by hand, or by a run that does not claim)."""
        ns = self.node.get_namespace().rstrip("/")
        return sorted(f"{ns}/{n}" for n, n_ns in self.node.get_node_names_and_namespaces()
                      if n_ns.rstrip("/") == ns and n in GRAPH)

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)
            if not self.ready_sent:
                self._ready()

    def _ready(self) -> None:
        """Ready (status.READY) once every report writer the graph shows, the plant's among them, is matched: the
        plant (wait_for_nodes) starts only then, so no report of even the shortest run is missed."""
        writers = self.node.get_publishers_info_by_topic(self.sub.topic_name)
        if any(i.node_name == PENDULUM_PLANT for i in writers) and self.sub.get_publisher_count() >= len(writers):
            self.ready_sent = True
            self._publish(status.READY, "ready", {"run": self.run_id})

    def take(self) -> list[status.Report]:
        with self.lock:
            new, self.new = self.new, []
        return new

    def final(self) -> dict | None:
        with self.lock:
            return next((r.values for r in reversed(self.reports) if r.kind == status.RUN
                         and r.values.get("state") in status.FINAL), None)

    def refused(self) -> list[dict]:
        with self.lock:
            return [{"node": r.node, "t": round(r.stamp_ns * 1e-9, 9), "name": r.values.get("name"),
                     "reason": r.values.get("reason")} for r in self.reports if r.kind == status.PARAMETERS]

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=2)
        self.executor.shutdown(timeout_sec=0.1)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


class Bringup:
    def __init__(self, sc: Scenario, out: Path, record: bool = True, composed: bool = False,
                 namespace: str | None = None, quiet: bool = False, nodes: list[str] | None = None,
                 live: list[str] | None = None, secure: Path | None = None):
        """nodes: the graph's nodes to start on this host (default: all, and the recorder unless record is off);
        without the plant here, the run ends when the plant (on another host) reports its end.
        live: the live view's ROS arguments (--live), or None.
        secure: an SROS2 keystore (#12): every process in its enclave, Enforce; checked (and the middleware probed)
        before any node starts."""
        self.sc = sc
        self.out = out
        self.nodes = list(nodes) if nodes else list(GRAPH) + ([MCAP_RECORDER] if record else [])
        self.waits = [MCAP_RECORDER] if record else [""]  # the graph waits for a recorder wherever it runs
        unknown = [n for n in self.nodes if n not in GRAPH + (MCAP_RECORDER,)]
        if unknown:
            raise BadInput(f"--nodes {','.join(unknown)}: not a node of the graph "
                           f"({', '.join(GRAPH + (MCAP_RECORDER,))})")
        if composed and nodes:
            raise BadInput("--nodes and --composed do not go together (composed: every node in one process)")
        self.record = MCAP_RECORDER in self.nodes
        pv = sc.node_values(PENDULUM_PLANT)
        if pv["sync"] == "realtime" and pv["dt"] < REALTIME_MIN_DT:
            raise BadInput(f"sync realtime: dt = {pv['dt']:g} s is shorter than the wall clock can be ticked at here "
                           f"({REALTIME_MIN_DT:g} s at least)")
        check_profiles()  # before any process: each would refuse it too, one line each
        self.composed = composed
        self.namespace = namespace
        self.quiet = quiet
        self.live = live  # --live: the live view's own ROS arguments (it is off the critical path, run_stats counts it)
        self.procs: list[Proc] = []
        self.env = dict(os.environ)
        self.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.env["PYTHONUNBUFFERED"] = "1"
        self.env.setdefault("RCUTILS_CONSOLE_OUTPUT_FORMAT", "[{severity}] [{name}]: {message}")
        self.secure = secure
        if secure is not None:

            if composed:
                raise BadInput("--secure and --composed do not go together (one enclave per node process)")
            started = self.nodes + ([LIVE_VIEW] if live is not None else []) + [WATCHER]
            self.env.update(security.secure(secure, started, self.env))
        self.signum: int | None = None
        self.signals = 0
        self.stop_reason: str | None = None
        self.run_id = uuid.uuid4().hex[:12]  # this experiment: every node's reports carry it

    # --- processes -----------------------------------------------------------------------------------------
    def echo(self, name: str, line: str) -> None:
        if not self.quiet and ("ERROR" in line or "WARN" in line or "error" in line or "Traceback" in line
                               or line.startswith(("mcap_recorder: wrote", "live_view: "))):
            print(f"[{name}] {line}", file=sys.stderr, flush=True)

    def start(self, name: str, mod: str, extra: list[str], pre: list[str] | None = None) -> Proc:
        if self.secure is not None:
            extra = extra + enclave_args(name)
        cmd = [sys.executable, "-m", mod] + (pre or []) + ros_args(self.sc, self.namespace, extra)
        # each node asks the kernel for a SIGTERM when this process dies (nodes/lifecycle.py: stop_with_parent)
        popen = subprocess.Popen(cmd, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 start_new_session=True)
        proc = Proc(name, popen)
        self.procs.append(proc)
        return proc

    def _on_signal(self, signum, _frame) -> None:
        self.signals += 1
        if self.signum is None:
            self.signum = signum

    # --- the run -------------------------------------------------------------------------------------------
    def run(self) -> int:
        bag = self.out / "bag"
        wait_args = ["-p", f"wait_for_nodes:={json.dumps(self.waits)}"]
        plant_waits = ["-p", f"wait_for_nodes:={json.dumps([w for w in self.waits if w] + [WATCHER])}"]
        rec_args = ["-p", f"output:={bag}", "-p", f"scenario:={self.sc.name}"]
        run_arg = ["-p", f"run_id:={self.run_id}"]
        wait_args, plant_waits, rec_args = wait_args + run_arg, plant_waits + run_arg, rec_args + run_arg
        old = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        t0 = time.monotonic()
        watcher = None
        try:
            if self.secure is not None:  # the watcher is a participant of this process: in its enclave too
                os.environ.update(environment(self.secure))
            watcher = ReportWatcher(self.namespace, self.run_id,
                                    enclave_args(WATCHER) if self.secure is not None else None)
            self._claim(watcher)
            if self.live is not None:  # its own process in either case, off the critical path; it stops with the nodes
                self.start(LIVE_VIEW, module(LIVE_VIEW), self.live)
            if self.composed:
                plant = self.start("composed", module("composed"), wait_args + (rec_args if self.record else []),
                                   ["--record", "--wait-for", WATCHER] if self.record else ["--wait-for", WATCHER])
                recorder = plant if self.record else None
            else:
                recorder = self.start(MCAP_RECORDER, module(MCAP_RECORDER), rec_args) if self.record else None
                plant = None
                for name in (n for n in GRAPH if n in self.nodes):
                    p = self.start(name, module(name), plant_waits if name == PENDULUM_PLANT else
                                   wait_args if name in CONTROLLERS else run_arg)
                    plant = p if name == PENDULUM_PLANT else plant
            for p in self.procs:
                threading.Thread(target=_pump, args=(p, self.echo), daemon=True).start()
            self._watch(plant, recorder, watcher)
            self._stop(plant, recorder)
            wall = time.monotonic() - t0
            return self.finish(plant, watcher, wall)
        finally:
            for p in self.procs:  # never leave one behind
                if p.alive:
                    p.signal(signal.SIGKILL)
                    _reap(p, 2.0)
            if watcher is not None:
                watcher.close()
            for s, h in old.items():
                signal.signal(s, h)

    def _claim(self, watcher: ReportWatcher) -> None:
        """Before any process: refuse to start beside another experiment in this namespace (an older run's claim, or
        graph nodes already running), in one line naming it (#19)."""
        time.sleep(CLAIM_WAIT_S)
        rival = watcher.rival()
        if rival is not None:
            raise BadInput(claim_line(rival, self.namespace))
        running = watcher.running_nodes()
        if running and not (self.nodes and PENDULUM_PLANT not in self.nodes):  # --nodes: the others run elsewhere
            mine = [n for n in running if n.rsplit("/", 1)[-1] in self.nodes]
            if mine:
                raise BadInput(f"graph nodes are already running in namespace {self.namespace or '/'}: "
                               f"{', '.join(mine)} (a by-hand graph or another run); stop them, or give --namespace")

    def _watch(self, plant: Proc | None, recorder: Proc | None, watcher: ReportWatcher) -> None:
        """Until the plant ends (here, or its end is reported from another host), a signal arrives or a node dies;
        progress from the plant's run reports."""
        while True:
            for r in watcher.take():
                if r.kind == status.RUN and r.node == PENDULUM_PLANT and not self.quiet:
                    v = r.values
                    if v.get("state") == status.RUNNING:
                        print(f"[{PENDULUM_PLANT}] progress t = {v['t']:.3f}/{(v['samples'] - 1) * v['dt']:.3f} s, "
                              f"{v['samples_per_s']:.0f} samples/s, real-time factor {v['real_time_factor']:.3f}",
                              file=sys.stderr, flush=True)
                    else:
                        print(f"[{PENDULUM_PLANT}] {r.message}", file=sys.stderr, flush=True)
            rival = watcher.rival()
            if rival is not None:  # discovery showed an older run only now: this one gives way
                self.stop_reason = claim_line(rival, self.namespace)
                print(f"{self.stop_reason}: stopping this run", file=sys.stderr, flush=True)
                return
            if self.signum is not None:
                self.stop_reason = f"{signal.Signals(self.signum).name} to adaptive-pendulum run"
                print(f"{self.stop_reason}: stopping every node", file=sys.stderr, flush=True)
                return
            for p in self.procs:
                _reap(p, 0.0)
            if (plant is not None and not plant.alive) or (plant is None and watcher.final() is not None):
                return
            dead = next((p for p in self.procs if not p.alive and p is not plant and p.name != LIVE_VIEW
                         and not (p is recorder and watcher.final() is not None)), None)
            if dead is not None:
                self.stop_reason = f"{dead.name} died ({dead.how()})"
                print(f"[{dead.name}] {dead.how()} while the run was going on: stopping the run", file=sys.stderr,
                      flush=True)
                return
            time.sleep(0.1)

    def _stop(self, plant: Proc | None, recorder: Proc | None) -> None:
        """The plant first, then the other nodes, the recorder last; SIGKILL what is left at the deadline.

        After a signal every process is gone within STOP_S. After the plant's own end the recorder closes by itself
        once the bag holds the last sample of every topic: it gets its drain time (drain_max) before a SIGINT."""
        stopped = self.stop_reason is not None
        drain = 0.0 if stopped else float(DRAIN_MAX_S)
        deadline = time.monotonic() + STOP_S + drain
        if plant is not None:
            plant.signal(signal.SIGINT)  # no sample after this one; the plant reports where it stopped
            if not stopped:  # the plant ends by itself once its readers have acknowledged every sample
                _reap(plant, max(0.0, min(ACK_WAIT_S, deadline - time.monotonic())))
        for p in self.procs:  # each delivers what is in flight, then leaves
            if p is not recorder and p is not plant:
                p.signal(signal.SIGINT)
        if recorder is not None and recorder is not plant:
            _reap(recorder, drain)  # after a normal end it closes by itself once every last sample is in
            recorder.signal(signal.SIGINT)
        for p in self.procs:
            _reap(p, max(0.0, deadline - time.monotonic()) if self.signals <= 1 else 0.0)
        for p in self.procs:
            if p.alive:
                print(f"[{p.name}] did not stop within {STOP_S:g} s: killed", file=sys.stderr)
                p.signal(signal.SIGKILL)
                _reap(p, 2.0)

    # --- results -------------------------------------------------------------------------------------------
    def _final_in_bag(self) -> status.Report | None:
        """The plant's end-of-run report as the recorder stored it: a short run (a composed one especially) can
        end before this process's watcher has matched the plant's diagnostics, and the report is gone with the
        plant; the recorder waits for it before it closes the bag."""
        if not self.record or not (self.out / "bag" / "metadata.yaml").is_file():
            return None
        try:
            reports = Bag(self.out / "bag", ["diagnostics"]).reports()
        except (BagError, OSError):
            return None
        return next((r for r in reversed(reports) if r.kind == status.RUN and r.node == PENDULUM_PLANT
                     and r.values.get("run") in (None, self.run_id)
                     and r.values.get("state") in status.FINAL), None)

    def finish(self, plant: Proc | None, watcher: ReportWatcher, wall: float) -> int:
        pv = self.sc.node_values(PENDULUM_PLANT)
        n = config.sample_count(pv["duration"], pv["dt"])
        final = watcher.final()
        if final is None and self.record:
            stored = self._final_in_bag()
            if stored is not None:
                final = stored.values
                if not self.quiet:
                    print(f"[{PENDULUM_PLANT}] {stored.message} (from the bag)", file=sys.stderr, flush=True)
        final = final or {}
        completed = final.get("state") == status.COMPLETE and self.stop_reason is None
        failed = [p for p in self.procs if p.returncode not in (0, None)]
        for p in failed:
            last = next((line for line in reversed(p.lines) if line.strip()), "")
            print(f"{p.name} failed ({p.how()}): {last}", file=sys.stderr)
        m, bag = None, self.out / "bag"
        problems = [f"{p.name}: {error_line(p)}" for p in failed if p.returncode == 2]  # bad input, a full disk
        cut, kept = bag_kept(bag, self.record, said=bool(problems))
        if self.record:
            try:
                m = metrics_from_bag(bag, salvage=cut)
            except BagError as exc:
                print(f"no metrics.json: {exc}", file=sys.stderr)
        stopped = None
        if not completed:
            at = (m or {}).get("stopped_early", {}) or {}
            reason = self.stop_reason or final.get("reason") or (f"{PENDULUM_PLANT} {plant.how()}" if plant else
                                                                 f"no end-of-run report from {PENDULUM_PLANT}")
            stopped = {"at_s": at.get("at_s", round((final.get("completed", 1) - 1) * pv["dt"], 9)), "reason": reason}
        stats = {"scenario": self.sc.name, "samples": n, "dt": pv["dt"], "duration": pv["duration"], "wall_s": wall,
                 "composed": self.composed, "recorded": self.record, "completed": completed, "nodes": self.nodes,
                 "state": final.get("state"), "stopped_early": stopped, "diverged_at_s": final.get("diverged_at_s"),
                 "samples_per_s": final.get("samples_per_s"), "real_time_factor": final.get("real_time_factor"),
                 "held": final.get("held") or {}, "held_first_s": final.get("held_first_s") or {},
                 "intruders": final.get("intruders") or {}, "intruders_first_s": final.get("intruders_first_s") or {},
                 "timing": final.get("timing"),
                 "refused_parameters": watcher.refused(), "run_id": self.run_id,
                 "other_runs_reports": dict(watcher.foreign),
                 "stalls": final.get("stalls"), "overload": final.get("overload"),
                 "processes": {p.name: {"exit_code": p.returncode, "cpu_s": p.cpu_s, "peak_rss_mb": p.peak_rss_mb}
                               for p in self.procs}}
        stats["cpu_s_per_sim_s"] = sum(p.cpu_s for p in self.procs) / pv["duration"]
        problems += write_all([(self.out / "run_stats.json", stats)], kept)
        if m is not None:
            if stopped is not None and m.get("diverged_at_s") is None:
                m["stopped_early"] = stopped
            problems += write_all([(self.out / "metrics.json", m)], kept)
        if problems:  # a full disk: one line naming what failed and what is kept
            raise BadInput("; ".join(problems) + "; kept " + (", ".join(kept) or "nothing"))
        if m is not None:
            if not self.quiet:
                print(table(m))
            print(f"wrote {self.out / 'metrics.json'} and {self.out / 'bag'}", file=sys.stderr)
        elif not self.record and completed:
            print("not recorded (--no-record): no metrics.json", file=sys.stderr)
        rate = final.get("samples_per_s")
        print(f"run_stats: {self.out / 'run_stats.json'}" + (f"; {rate:.0f} samples/s" if rate else ""),
              file=sys.stderr)
        if self.signum is not None:
            return 128 + self.signum
        return 0 if completed and not failed else 1
