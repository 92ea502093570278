"""`adaptive-pendulum run`: the graph of Fig. 1 / Fig. 2 as separate OS processes (or one, --composed).

Starts the recorder (unless --no-record), the four nodes, shows the plant's progress, stops every process cleanly
at the end or on Ctrl-C, returns non-zero if any node failed, and writes DIR/metrics.json (from the recorded bag)
and DIR/run_stats.json (per process: exit code, CPU seconds, peak RSS; samples/s, real-time factor).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from .core.experiment import sample_count
from .core.parameters import BY_NAME, PLANT
from .core.scenario import Scenario

GRAPH = ("trajectory_generator", "pd_controller", "feedforward_controller", "pendulum_plant")
RECORDER = "mcap_recorder"
WAITERS = BY_NAME["wait_for_nodes"].nodes  # the nodes that hold sample 0 until the recorder subscribes


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    returncode: int | None = None
    cpu_s: float = 0.0
    peak_rss_mb: float = 0.0
    lines: list[str] = field(default_factory=list)


def ros_args(sc: Scenario, overrides: dict, namespace: str | None, extra: list[str] | None = None) -> list[str]:
    args = ["--ros-args", "--params-file", str(sc.path), "-p", "use_sim_time:=true"]
    for k, v in overrides.items():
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
        pid, status, ru = os.wait4(proc.popen.pid, os.WNOHANG)
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            proc.popen.returncode = proc.returncode
            proc.cpu_s = ru.ru_utime + ru.ru_stime
            proc.peak_rss_mb = ru.ru_maxrss / 1024.0
            return
        if time.monotonic() > deadline:
            return
        time.sleep(0.02)


class Bringup:
    def __init__(self, scenario: str, out: Path, duration: float | None = None, record: bool = True,
                 composed: bool = False, namespace: str | None = None, quiet: bool = False):
        self.sc = Scenario.load(scenario, {"duration": duration} if duration is not None else {})
        self.out = out
        self.record = record
        self.composed = composed
        self.namespace = namespace
        self.quiet = quiet
        self.procs: list[Proc] = []
        self.env = dict(os.environ)
        self.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.env["PYTHONUNBUFFERED"] = "1"
        self.env.setdefault("RCUTILS_CONSOLE_OUTPUT_FORMAT", "[{severity}] [{name}]: {message}")

    def echo(self, name: str, line: str) -> None:
        if self.quiet:
            return
        if name == "pendulum_plant" or name == "composed" or "ERROR" in line or "error" in line or "WARN" in line:
            print(f"[{name}] {line}", file=sys.stderr, flush=True)

    def start(self, name: str, module: str, extra: list[str], pre: list[str] | None = None) -> Proc:
        cmd = [sys.executable, "-m", module] + (pre or []) + ros_args(self.sc, self.sc.ros_overrides(), self.namespace, extra)
        popen = subprocess.Popen(cmd, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 start_new_session=True)
        proc = Proc(name, popen)
        threading.Thread(target=_pump, args=(proc, self.echo), daemon=True).start()
        self.procs.append(proc)
        return proc

    def run(self) -> int:
        self.out.mkdir(parents=True, exist_ok=True)
        bag = self.out / "bag"
        if self.record and bag.exists():
            raise ValueError(f"{bag} exists already: choose another --out or remove it")
        waits = [RECORDER] if self.record else []
        plant_extra = ["-p", f"wait_for_nodes:={json.dumps(waits or [''])}"]
        t0 = time.monotonic()
        recorder = None
        if self.composed:
            extra = plant_extra + (["-p", f"output:={bag}"] if self.record else [])
            plant = self.start("composed", "adaptive_pendulum.nodes.composed", extra, ["--record"] if self.record else [])
        else:
            if self.record:
                recorder = self.start(RECORDER, f"adaptive_pendulum.nodes.{RECORDER}",
                                      ["-p", f"output:={bag}", "-p", f"scenario:={self.sc.name}"])
            for name in GRAPH[:-1]:  # the controllers wait for the recorder on their topics too
                self.start(name, f"adaptive_pendulum.nodes.{name}", plant_extra if name in WAITERS else [])
            plant = self.start("pendulum_plant", "adaptive_pendulum.nodes.pendulum_plant", plant_extra)
        interrupted = False
        try:
            while plant.returncode is None:
                _reap(plant, 0.2)
                for p in self.procs:
                    if p is not plant and p.returncode is None:
                        _reap(p, 0.0)
                        if p.returncode is not None:
                            print(f"[{p.name}] exited with code {p.returncode} while the run was going on", file=sys.stderr)
                            plant.popen.send_signal(signal.SIGINT)
        except KeyboardInterrupt:
            interrupted = True
            print("interrupted: stopping every node", file=sys.stderr)
        wall = time.monotonic() - t0
        if recorder is not None and not interrupted:
            time.sleep(1.0)  # the recorder drains what is still in flight
        for p in self.procs:
            if p.returncode is None:
                p.popen.send_signal(signal.SIGINT)
        for p in self.procs:
            _reap(p, 10.0)
            if p.returncode is None:
                p.popen.kill()
                _reap(p, 5.0)
        return self.finish(plant, wall, interrupted)

    def finish(self, plant: Proc, wall: float, interrupted: bool) -> int:
        pv = self.sc.node_values(PLANT)
        n = sample_count(pv["duration"], pv["dt"])
        completed = plant.returncode == 0 and any("run complete" in line for line in plant.lines)
        rate = next((float(line.split("(")[1].split()[0]) for line in plant.lines if "run complete" in line), None)
        stats = {"scenario": self.sc.name, "samples": n, "dt": pv["dt"], "duration": pv["duration"], "wall_s": wall,
                 "composed": self.composed, "recorded": self.record, "completed": completed,
                 "samples_per_s": rate, "real_time_factor": (rate * pv["dt"]) if rate else None,
                 "processes": {p.name: {"exit_code": p.returncode, "cpu_s": p.cpu_s, "peak_rss_mb": p.peak_rss_mb}
                               for p in self.procs}}
        stats["cpu_s_per_sim_s"] = sum(p.cpu_s for p in self.procs) / pv["duration"]
        failed = [p for p in self.procs if p.returncode not in (0, None)]
        for p in failed:
            last = next((line for line in reversed(p.lines) if line.strip()), "")
            print(f"{p.name} failed (exit code {p.returncode}): {last}", file=sys.stderr)
        (self.out / "run_stats.json").write_text(json.dumps(stats, indent=2))
        if completed and self.record and not failed:
            from .bag.analysis import metrics_from_bag
            from .report import table

            m = metrics_from_bag(self.out / "bag")
            (self.out / "metrics.json").write_text(json.dumps(m, indent=2))
            print(table(m))
            print(f"wrote {self.out / 'metrics.json'} and {self.out / 'bag'}")
        elif completed and not self.record:
            print("not recorded (--no-record): no metrics.json", file=sys.stderr)
        print(f"run_stats: {self.out / 'run_stats.json'}" + (f"; {rate:.0f} samples/s" if rate else ""), file=sys.stderr)
        if interrupted:
            return 130
        return 0 if completed and not failed else 1
