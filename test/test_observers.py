"""No reader outside the graph can stop an experiment or hold its services (#19): observers that subscribe
RELIABLE, KEEP_ALL to every per-sample topic and fall behind (5 ms per callback) or never spin, in the middle of one
lockstep run. The run goes on, no writer waits for a reader, its bag (the recorder is a member) holds every sample
and equals the offline run bit for bit, the observers miss samples, and every node's parameter services answer
within 1 s all along (AsyncParameterClient from this process, as `ros2 param get`). A reader frozen with SIGSTOP is not
here: in some runs it stalls the graph's writers through Fast DDS's shared memory (under LOCALHOST rmw_fastrtps
always adds it; py-spy: publish waits in SharedMemTransport open_port_internal's 2 s lock, eProsima/Fast-DDS#6117),
in others not, so a test of it passes or fails by chance (#19 open; doc/running.md, bench/observers.py)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.bag.analysis import load
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.graph import GRAPH
from graph_harness import Watcher
from run_harness import RunProcess

pytestmark = [pytest.mark.graph, pytest.mark.slow, pytest.mark.timeout(300)]
HERE = Path(__file__).resolve().parent
OBSERVED_S = 30.0


class Observer:
    def __init__(self, mode: str, env: dict):
        self.popen = subprocess.Popen([sys.executable, str(HERE / "support" / "observer.py"), mode], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        threading.Thread(target=lambda: [self.lines.append(x) for x in self.popen.stdout], daemon=True).start()

    def observing(self) -> bool:
        return any("observing" in x for x in self.lines)

    def stop(self) -> str:
        self.popen.send_signal(signal.SIGCONT)
        self.popen.send_signal(signal.SIGINT)
        try:
            self.popen.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.popen.kill()
        time.sleep(0.2)
        return "".join(self.lines)


def test_slow_and_silent_observers_neither_stop_the_run_nor_hold_its_services(ros_env, tmp_path):
    out = tmp_path / "run"
    observers = {m: Observer(m, ros_env) for m in ("slow", "nospin")}
    run = RunProcess(["run", "--scenario", "paper_gas_compact", "-p", "dt:=0.001", "--duration", "600",
                      "--out", str(out)], ros_env)
    w = Watcher(ros_env, 1e-3, data="none")
    worst = {}
    try:
        assert run.wait_for("progress t =", 120), run.text[-3000:]
        deadline = time.monotonic() + 30
        while not all(o.observing() for o in observers.values()):
            assert time.monotonic() < deadline, {m: o.lines for m, o in observers.items()}
            time.sleep(0.1)
        for node in GRAPH:  # the clients made and their services discovered first: what is timed is the answer
            w.get_params(node, ["dt"], timeout=30.0)
        t0 = time.monotonic()
        while time.monotonic() - t0 < OBSERVED_S:  # every node's services answer within 1 s all along
            for node in GRAPH:
                a = time.perf_counter()
                w.get_params(node, ["dt"], timeout=5.0)
                worst[node] = max(worst.get(node, 0.0), time.perf_counter() - a)
            time.sleep(0.5)
        time.sleep(2.0)
        run.popen.send_signal(signal.SIGINT)
        rc = run.wait(60)
    finally:
        w.close()
        texts = {m: o.stop() for m, o in observers.items()}
        if run.popen.poll() is None:
            run.popen.kill()
    assert rc == 130, run.text[-3000:]
    assert max(worst.values()) < 1.0, worst
    assert "no reader took the sample" not in run.text and "does not keep up" not in run.text, run.text[-3000:]
    # the bag is whole and equals the offline run bit for bit, over the 30 s and more that ran
    r = load(out / "bag")
    n = r.samples_recorded
    assert n > 1000, n  # at least a second of simulated time (the rate itself: bench/observers.py)
    ref = Experiment.from_scenario(Scenario.load("paper_gas_compact", {"dt": 0.001, "duration": 600.0})).run()
    assert np.array_equal(r.estimates[:n], ref.estimates[:n]) and np.array_equal(r.state[:n], ref.state[:n])
    # the observers missed samples (or got them late), the graph did not wait for them
    got = {m: int(t.split("'joint_states': ")[1].split(",")[0]) for m, t in texts.items() if "got" in t}
    assert got.get("nospin", 0) < n and got.get("slow", 0) < n, (got, n)
