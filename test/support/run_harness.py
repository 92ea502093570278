"""`adaptive-pendulum run` as a real process: its output as it comes, its children, real signals, the process table."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import psutil


class RunProcess:
    def __init__(self, args: list[str], env: dict, cwd=None):
        self.popen = subprocess.Popen([sys.executable, "-m", "adaptive_pendulum", *args], env=env, cwd=cwd,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out: list[str] = []
        self.err: list[str] = []
        for stream, lines in ((self.popen.stdout, self.out), (self.popen.stderr, self.err)):
            threading.Thread(target=lambda s=stream, ls=lines: [ls.append(x) for x in s], daemon=True).start()

    @property
    def text(self) -> str:
        return "".join(self.out) + "".join(self.err)

    def wait_for(self, words: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if words in self.text:
                return True
            if self.popen.poll() is not None:
                return words in self.text
            time.sleep(0.05)
        return False

    def children(self) -> list[psutil.Process]:
        return psutil.Process(self.popen.pid).children(recursive=True)

    def child(self, module: str) -> psutil.Process:
        return next(p for p in self.children() if module in " ".join(p.cmdline()))

    def wait(self, timeout: float) -> int:
        rc = self.popen.wait(timeout=timeout)
        time.sleep(0.2)  # the output threads read to the end
        return rc


def alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    """The processes still in the process table (a zombie is gone for this purpose: its parent reaps it)."""
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def wait_gone(procs: list[psutil.Process], timeout: float) -> float | None:
    """Seconds until none of `procs` is left, or None if some still are after `timeout`."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if not alive(procs):
            return time.monotonic() - t0
        time.sleep(0.05)
    return None


def run_pausing(args: list[str], env: dict, module: str, seconds: float, after: float = 0.0) -> tuple[RunProcess, int]:
    """`adaptive-pendulum ARGS`; once it makes progress, SIGSTOP the child running `module` for `seconds` (`after`
    seconds later), then SIGCONT it; (the run, its exit code)."""
    import signal

    run = RunProcess(args, env)
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        proc = run.child(module)
        time.sleep(after)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(seconds)
        proc.send_signal(signal.SIGCONT)
        rc = run.wait(120)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    return run, rc


def how_it_ran(metrics: dict) -> dict:
    """Take out of a graph run's metrics what only says how it ran (its lockstep timing, its stalls on a busy
    machine), which the offline loop has not; the rest must equal the offline run's. Returns the timing."""
    timing = metrics.pop("timing")
    events = metrics.get("events")
    if events is not None:
        events.pop("stalls", None)
        if not events:
            del metrics["events"]
    return timing
