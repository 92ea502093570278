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

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..core.params.table import BY_NAME
from ..core.errors import BadInput
from ..core.params.scenario import Scenario
from ..graph import (CONTROLLERS, FEEDFORWARD_CONTROLLER, GRAPH, LIVE_VIEW, MCAP_RECORDER, PD_CONTROLLER,
                     PENDULUM_PLANT, TRAJECTORY_GENERATOR, module)
from ..deploy.middleware import check_profiles
from ..core.sync.timing import REALTIME_MIN_DT
from ..wire import status
from ..deploy import security
from ..deploy.security import enclave_args
from ..deploy.security import environment
from .manager import Manager
from .results import finish
from .processes import Proc, param_args, pump, reap, ros_args, run_values, stop_all
from .claims import claim_line, join, refuse_rivals
from .watcher import WATCHER, ReportWatcher, progress_line

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
STOP_S = 5.0  # every process gone within this after a signal
END_S = 10.0  # after the run's own end (shutdown transitions): a secure graph on a busy machine takes 3-6 s
DRAIN_MAX_S = BY_NAME["drain_max"].default  # the recorder's own bound on waiting for the last samples
ACK_WAIT_S = 12.0  # a node's own bound on waiting for its readers' acknowledgements is 10 s (nodes/params.py)
UP_S = 180.0  # the longest the node processes may take to come up (imports; a busy machine)
CLAIM_WAIT_S = 1.0  # before any process: how long discovery may take to show another run's claim or graph nodes


class Bringup:
    def __init__(self, sc: Scenario, out: Path, record: bool = True, composed: bool = False,
                 namespace: str | None = None, quiet: bool = False, nodes: list[str] | None = None,
                 live: list[str] | None = None, secure: Path | None = None):
        """nodes: the graph's nodes to start on this host (default: all, and the recorder unless record is off);
        without the plant here, the run ends when the plant (on another host) reports its end.
        live: the live view's ROS arguments (--live), or None.
        secure: an SROS2 keystore (#12): every process in its enclave, Enforce; checked (and the middleware probed)
        before any node starts."""
        self.sc, self.out = sc, out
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
        self.composed, self.namespace, self.quiet = composed, namespace, quiet
        self.live = live  # --live: the live view's own ROS arguments (it is off the critical path, run_stats counts it)
        self.procs: list[Proc] = []
        self.env = dict(os.environ)
        self.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.env["PYTHONUNBUFFERED"] = "1"
        self.env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")  # the nodes' log lines as they come
        self.env.setdefault("RCUTILS_CONSOLE_OUTPUT_FORMAT", "[{severity}] [{name}]: {message}")
        self.secure = secure
        if secure is not None:
            if composed:
                raise BadInput("--secure and --composed do not go together (one enclave per node process)")
            started = self.nodes + ([LIVE_VIEW] if live is not None else []) + [WATCHER]
            self.env.update(security.secure(secure, started, self.env, namespace))  # the probe's enclave too
        self.signum: int | None = None
        self.signals, self.stop_reason = 0, None
        self.refused = False  # a node refused its configuration (bad input: exit 2)
        self.run_id = status.new_run_id()  # this experiment: every node's reports carry it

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
        return self.run_many([(self.sc, self.out)])[0]

    def run_many(self, plan: list[tuple[Scenario, Path]]) -> list[int]:
        """Experiments one after the other on one graph (#25): the processes start once; between two experiments
        every node is deactivated and cleaned up, given the next scenario's parameters (read-only ones included) and
        configured and activated again; the recorder writes a bag per experiment. Each experiment's exit code."""
        old = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        codes: list[int] = []
        self.watcher = None
        try:
            self._start_graph()
            for i, (sc, out) in enumerate(plan):
                if i and not self._next(sc, out):
                    codes.append(2 if self.refused else 1)
                    break
                codes.append(self._experiment(last=i == len(plan) - 1))
                if self.stop_reason is not None:
                    break
        finally:
            self._stop_graph()
            for p in self.procs:  # never leave one behind
                if p.alive:
                    p.signal(signal.SIGKILL)
                    reap(p, 2.0)
            if self.watcher is not None:
                self.watcher.close()
            for s, h in old.items():
                signal.signal(s, h)
        return codes

    def _node_args(self) -> dict[str, list[str]]:
        """Each node's own arguments (processes.py run_values), as -p NAME:=VALUE."""
        return {n: param_args(run_values(n, self.run_id, self.out, self.sc.name, self.waits))
                for n in (PENDULUM_PLANT, MCAP_RECORDER, *CONTROLLERS, TRAJECTORY_GENERATOR)}

    def _start_graph(self) -> None:
        if self.secure is not None:  # the watcher is a participant of this process: in its enclave too
            os.environ.update(environment(self.secure))
        self.watcher = ReportWatcher(self.namespace, self.run_id,
                                     enclave_args(WATCHER) if self.secure is not None else None, self.nodes)
        self.t0 = time.monotonic()
        time.sleep(CLAIM_WAIT_S)  # discovery shows another run's claim, or graph nodes already running
        refuse_rivals(self.watcher, self.nodes, self.namespace)
        if PENDULUM_PLANT not in self.nodes:  # a part of the graph ("Across machines") joins the plant's run
            self.run_id = join(self.watcher, self.namespace, self.quiet, lambda: self.signum is not None)
        if self.live is not None:  # its own process in either case, off the critical path; it stops with the nodes
            self.start(LIVE_VIEW, module(LIVE_VIEW), self.live)
        args = self._node_args()
        if self.composed:
            self.plant = self.start("composed", module("composed"), sum(args.values(), []),
                                    ["--record", "--wait-for", WATCHER] if self.record else ["--wait-for", WATCHER])
            self.recorder = self.plant if self.record else None
        else:
            self.recorder = self.start(MCAP_RECORDER, module(MCAP_RECORDER), args[MCAP_RECORDER]) \
                if self.record else None
            self.plant = None
            for name in (n for n in GRAPH if n in self.nodes):
                p = self.start(name, module(name), args[name])
                self.plant = p if name == PENDULUM_PLANT else self.plant
        for p in self.procs:
            threading.Thread(target=pump, args=(p, self.echo), daemon=True).start()
        self.manager = Manager(self.watcher.node, self.namespace)

    def _experiment(self, last: bool) -> int:
        """One experiment on the graph: up in order, watched to its end, its results written (after the last one
        the graph is stopped first: run_stats holds each process's CPU and memory)."""
        t0 = time.monotonic()
        if self._bring_up(self.manager, self.watcher):
            self._watch(self.plant, self.recorder, self.watcher)
        if self.stop_reason is None:  # the run's own end: the recorder closes its bag once every last sample is in
            until = time.monotonic() + float(DRAIN_MAX_S)
            while self.record and self.watcher.bag_closed() is None and time.monotonic() < until \
                    and (self.recorder is None or self.recorder.alive) and self.signum is None:
                time.sleep(0.05)
        else:
            self._stop(self.plant, self.recorder)
        if last or self.stop_reason is not None:
            self._stop_graph()
        return finish(self, self.plant, self.watcher, time.monotonic() - t0)

    def _next(self, sc: Scenario, out: Path) -> bool:
        """The next experiment's parameters: every node deactivated and cleaned up (the plant first), then given
        them through its own parameter services (#25)."""
        self.sc, self.out, self.run_id = sc, out, status.new_run_id()
        self.watcher.new_run(self.run_id)
        try:
            for label in ("deactivate", "cleanup"):
                for n in [PENDULUM_PLANT] + [m for m in self.managed() if m != PENDULUM_PLANT]:
                    if n in self.nodes and self.manager.state(n) != {"deactivate": "inactive",
                                                                     "cleanup": "unconfigured"}[label]:
                        self.manager.transition(n, label)
            refused = []
            for n in self.managed():
                values = {k: v for k, v in sc.node_values(n).items() if v is not None}
                refused += self.manager.set_parameters(n, {**values, **run_values(n, self.run_id, out, sc.name,
                                                                                  self.waits)})
            if refused:
                raise BadInput("the next experiment's parameters were refused: " + "; ".join(refused))
        except BadInput as exc:
            self.stop_reason, self.refused = str(exc), True
            print(f"{exc}: stopping", file=sys.stderr, flush=True)
            return False
        return True

    def _stop_graph(self) -> None:
        """Every node by its shutdown transition (the plant first), then signals (processes.py stop_all)."""
        if not any(p.alive for p in self.procs):
            return
        ending = getattr(self, "manager", None) is not None and self.signum is None
        for n in self.managed() if ending else []:
            if any(p.alive for p in self.procs if p.name in (n, "composed")):
                try:
                    self.manager.transition(n, "shutdown", timeout=STOP_S)
                except BadInput:
                    pass  # the signals
        stop_all(self.procs, END_S if ending else STOP_S, patient=self.signals <= 1, ending=ending)

    def managed(self) -> list[str]:
        """The nodes this process steps, in the order they are configured and activated: the plant last."""
        order = [MCAP_RECORDER, TRAJECTORY_GENERATOR, PD_CONTROLLER, FEEDFORWARD_CONTROLLER, PENDULUM_PLANT]
        return [n for n in order if n in self.nodes]

    def _bring_up(self, manager: Manager, watcher: ReportWatcher) -> bool:
        """configure, then activate, every node of this host in order (the plant last); False (and why) when one
        refuses or does not come up."""
        nodes = self.managed()
        alive = lambda: all(p.alive for p in self.procs if p.name != LIVE_VIEW)  # noqa: E731
        try:
            manager.wait(nodes, UP_S, alive)
            for label in ("configure", "activate"):
                for n in nodes:
                    if not manager.transition(n, label):
                        why = watcher.transition_error(n) or "see its log"
                        raise BadInput(f"{n} could not {label}: {why}")
        except BadInput as exc:
            self.stop_reason, self.refused = str(exc), True
            print(f"{exc}: stopping the run", file=sys.stderr, flush=True)
            return False
        return True

    def _watch(self, plant: Proc | None, recorder: Proc | None, watcher: ReportWatcher) -> None:
        """Until the plant ends (here, or its end is reported from another host), a signal arrives or a node dies;
        progress from the plant's run reports."""
        while True:
            for line in filter(None, map(progress_line, watcher.take())):
                if not self.quiet:
                    print(line, file=sys.stderr, flush=True)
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
                reap(p, 0.0)
            if (plant is not None and not plant.alive) or watcher.final() is not None:
                return
            dead = next((p for p in self.procs if not p.alive and p is not plant and p.name != LIVE_VIEW
                         and not (watcher.final() is not None and p.returncode == 0)), None)  # ended with the run
            if dead is not None:
                self.stop_reason = f"{dead.name} died ({dead.how()})"
                print(f"[{dead.name}] {dead.how()} while the run was going on: stopping the run", file=sys.stderr,
                      flush=True)
                return
            time.sleep(0.1)

    def _stop(self, plant: Proc | None, recorder: Proc | None) -> None:
        """After a signal or a failure: the plant first by SIGINT (it reports where it stopped and delivers what is
        in flight), the recorder's drain (it closes a whole bag), then _stop_graph for the others."""
        deadline = time.monotonic() + STOP_S
        if plant is not None:
            plant.signal(signal.SIGINT)
            reap(plant, max(0.0, deadline - time.monotonic()) if self.signals <= 1 else 0.0)
        if recorder is not None and recorder is not plant:
            recorder.signal(signal.SIGINT)  # it drains what is in flight, closes the bag, and leaves
            reap(recorder, max(0.0, deadline - time.monotonic()) if self.signals <= 1 else 0.0)
