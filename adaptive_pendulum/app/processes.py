"""The node processes of `adaptive-pendulum run`: each one's command line, its output as it comes, and its end
(wait4: exit code, CPU seconds, peak RSS)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..core.params.scenario import Scenario
from ..graph import CONTROLLERS, LIVE_VIEW, MCAP_RECORDER, PENDULUM_PLANT, RUN_BRINGUP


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


def pump(proc: Proc, echo) -> None:
    for raw in proc.popen.stdout:
        line = raw.rstrip("\n")
        proc.lines.append(line)
        del proc.lines[:-200]
        echo(proc.name, line)


def reap(proc: Proc, timeout: float) -> None:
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


def stop_all(procs: list[Proc], within: float, patient: bool = True, ending: bool = False) -> None:
    """Every process gone within `within` s: SIGINT, then SIGKILL for what is left at the deadline (named); `ending`
    (they were told to end, by their shutdown transition): their own end first (the live view aside). Not patient (a
    second signal): no waiting after SIGINT."""
    deadline = time.monotonic() + within
    for p in procs if ending else []:
        if p.name != LIVE_VIEW:
            reap(p, max(0.0, deadline - time.monotonic()))
    for p in procs:
        p.signal(signal.SIGINT)
    for p in procs:
        reap(p, max(0.0, deadline - time.monotonic()) if patient else 0.0)
    for p in procs:
        if p.alive:
            print(f"[{p.name}] did not stop within {within:g} s: killed", file=sys.stderr)
            p.signal(signal.SIGKILL)
            reap(p, 2.0)


def run_values(node: str, run_id: str, out: Path, scenario: str, waits: list[str]) -> dict:
    """What `run` gives each node beside the scenario: this run's id, managed (the bring-up steps it, #25: autostart
    and end_with_run off), the recorder's bag, the waits (the plant also waits for the bring-up's watcher)."""
    values: dict = {"run_id": run_id, "autostart": False, "end_with_run": False}
    if node == MCAP_RECORDER:
        values.update({"output": str(out / "bag"), "scenario": scenario})
    elif node == PENDULUM_PLANT:
        values["wait_for_nodes"] = [w for w in waits if w] + [RUN_BRINGUP]
    elif node in CONTROLLERS:
        values["wait_for_nodes"] = list(waits)
    return values


def param_args(values: dict) -> list[str]:
    """-p NAME:=VALUE arguments (lists as YAML flow sequences, booleans as true/false)."""
    text = lambda v: json.dumps(v) if isinstance(v, list) else str(v).lower() if isinstance(v, bool) else str(v)  # noqa: E731
    return [a for k, v in values.items() for a in ("-p", f"{k}:={text(v)}")]
