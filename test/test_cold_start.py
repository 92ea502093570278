"""A first run after a fresh install, under load: every kernel a node may run is compiled (or loaded from numba's
cache) before the node reports ready, so the plant's sample 0 never waits on a compiler."""

from __future__ import annotations

import json
import subprocess
import sys

import psutil
import pytest

from run_harness import RunProcess, alive

pytestmark = pytest.mark.timeout(400)


def test_a_graph_with_an_empty_numba_cache_and_every_core_busy_runs(ros_env, tmp_path):
    import os

    env = {**ros_env, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # nothing compiled yet
    # twice as many busy processes as cores, each in a session of its own: with the scheduler's autogroups (Linux
    # groups processes by session) burners sharing one session would leave every node a core's fair share
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
               for _ in range(2 * (os.cpu_count() or 2))]
    try:
        run = RunProcess(["run", "--scenario", "paper_craig", "-p", "dt:=0.001", "--duration", "0.3",
                          "--out", str(tmp_path / "run")], env)
        rc = run.wait(360)
    finally:
        for b in burners:
            b.kill()
            b.wait()
    assert rc == 0, run.text[-4000:]
    assert "no contribution" not in run.text and "Traceback" not in run.text
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["samples"] == 301, run.text[-4000:]
    assert any((tmp_path / "numba").rglob("*.nbi")), "the nodes compiled into the given cache"
    assert not alive([psutil.Process(b.pid) for b in burners if psutil.pid_exists(b.pid)])
