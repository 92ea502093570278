"""The intruder (support/intruder.py: a node publishing on a graph topic) as the tests start and stop it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

INTRUDER = Path(__file__).resolve().parent / "intruder.py"


def start_intruder(env: dict, name: str = "intruder", topic: str = "pd/effort",
                   ros: list[str] | None = None) -> subprocess.Popen:
    """The intruder's process, started (see up())."""
    cmd = [sys.executable, str(INTRUDER), name, topic] + (["--ros-args", *ros] if ros else [])
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def up(p: subprocess.Popen) -> bool:
    """Whether the intruder says it is up (rcl's log lines may come first); False when it ended without."""
    for line in p.stdout:
        if line.strip() == "intruder: up":
            return True
    return False


def intruder(env: dict, name: str = "intruder", topic: str = "pd/effort") -> subprocess.Popen:
    """An intruder that is up."""
    p = start_intruder(env, name, topic)
    assert up(p), "the intruder did not come up"
    return p


def stop_intruder(p: subprocess.Popen, timeout: float = 15.0) -> str:
    """SIGINT, and what it printed (killed after `timeout` s)."""
    if p.poll() is None:
        p.send_signal(2)
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
    return out
