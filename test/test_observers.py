"""No reader outside the graph can stop an experiment or hold its services (#19): observers that subscribe
RELIABLE, KEEP_ALL to every per-sample topic and fall behind (5 ms per callback) or never spin, in the middle of one
lockstep run. The run goes on, no writer waits for a reader, its bag (the recorder is a member) holds every sample
and equals the offline run bit for bit, the observers miss samples, and every node's parameter services answer all
along (AsyncParameterClient from this process, as `ros2 param get`), nine answers in ten within 0.5 s. Not every one
within 1 s: under these observers Fast DDS's shared memory drops a message now and then (py-spy: the nodes' spins wait
idle meanwhile), and a dropped request or sample waits for its writer's next heartbeat (3 s by default; answers of
1.0-2.7 s and lockstep stalls of 1-2.8 s seen, about one per minute; #19 open, doc/running.md). What the node itself
does is checked alone: its parameter reads answer within 1 s while its spin is held. A reader frozen with SIGSTOP is not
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
    answers: dict[str, list[float]] = {node: [] for node in GRAPH}
    try:
        assert run.wait_for("progress t =", 120), run.text[-3000:]
        deadline = time.monotonic() + 30
        while not all(o.observing() for o in observers.values()):
            assert time.monotonic() < deadline, {m: o.lines for m, o in observers.items()}
            time.sleep(0.1)
        for node in GRAPH:  # the clients made and their services discovered first: what is timed is the answer
            w.get_params(node, ["dt"], timeout=30.0)
        t0 = time.monotonic()
        while time.monotonic() - t0 < OBSERVED_S:  # every node's services answer all along
            for node in GRAPH:
                a = time.perf_counter()
                w.get_params(node, ["dt"], timeout=10.0)
                answers[node].append(time.perf_counter() - a)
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
    p90 = {node: float(np.percentile(a, 90)) for node, a in answers.items()}
    worst = {node: max(a) for node, a in answers.items()}
    assert max(p90.values()) < 0.5, (p90, worst, run.text[-3000:])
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


def test_parameter_reads_answer_within_1_s_while_the_spin_is_held(ros_env):
    """A pd_controller whose spin is held 3 s at a time (test/support/held_node.py: its poll() sleeps, as a publish
    that waits in the middleware holds it): `ros2 param get` (AsyncParameterClient from this process) still answers
    within 1 s all along, from the process's service thread (nodes/process.py ServiceThread); a set waits for the
    spin (it is applied between two samples)."""
    popen = subprocess.Popen([sys.executable, str(HERE / "support" / "held_node.py"), "--ros-args", "-p",
                              "use_sim_time:=true"], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: [lines.append(x) for x in popen.stdout], daemon=True).start()
    w = Watcher(ros_env, 1e-3, data="none")
    worst = 0.0
    try:
        w.get_params("pd_controller", ["kp"], timeout=60.0)  # the client made and the services discovered
        t0 = time.monotonic()
        while time.monotonic() - t0 < 10.0:
            a = time.perf_counter()
            w.get_params("pd_controller", ["kp"], timeout=10.0)
            worst = max(worst, time.perf_counter() - a)
            time.sleep(0.1)
    finally:
        w.close()
        popen.send_signal(signal.SIGINT)
        try:
            popen.wait(timeout=20)
        except subprocess.TimeoutExpired:
            popen.kill()
    holds = sum(x.strip() == "held" for x in lines)
    assert holds >= 2, "".join(lines)[-2000:]  # the spin was held (3 s each) while the reads were timed
    assert worst < 1.0, (worst, "".join(lines)[-2000:])
