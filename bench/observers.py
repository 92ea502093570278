"""Issue 19: what observers outside the graph cost a lockstep run, side by side in one invocation.

Each repetition runs `adaptive-pendulum run --scenario paper_gas_compact -p dt:=0.001 --duration D` (separate
processes, recorder on) twice, interleaved: unobserved, and with three observers of test/support/observer.py subscribed
RELIABLE, KEEP_ALL to every per-sample topic: one that takes 5 ms per callback, one that never spins and one frozen
with SIGSTOP for the whole run. Prints the medians and the ratio observed / unobserved (target >= 0.9).

    python bench/observers.py --reps 3 --duration 8
    python bench/observers.py --modes fast --observer-profile config/fastdds_observer.xml   # the frozen one, on UDP

AP_OBSERVER_NICE=19 runs the observers under `nice -n 19` (it did not help: doc/running.md).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OBSERVER = ROOT / "test" / "support" / "observer.py"


MODES = ("slow", "nospin", "fast")


def observers(env: dict, modes=MODES, profile: str | None = None) -> list[subprocess.Popen]:
    """The observers (test/support/observer.py), each in a process of its own; `profile`: their Fast DDS profile."""
    env = {**env, **({"FASTRTPS_DEFAULT_PROFILES_FILE": profile} if profile else {})}
    nice = ["nice", "-n", env["AP_OBSERVER_NICE"]] if env.get("AP_OBSERVER_NICE") else []
    return [subprocess.Popen([*nice, sys.executable, str(OBSERVER), mode], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True) for mode in modes]


def one(duration: float, domain: int, observed: bool, modes=MODES, profile: str | None = None) -> float | None:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "PYTHONPATH": str(ROOT)}
    obs = observers(env, modes, profile) if observed else []
    frozen_one = obs[modes.index("fast")] if "fast" in modes and obs else None
    try:
        if obs:  # every observer subscribed before the run (each prints "observing" once it sees the topics)
            time.sleep(3.0)
        with tempfile.TemporaryDirectory() as tmp:
            run = subprocess.Popen([sys.executable, "-m", "adaptive_pendulum", "run", "--scenario", "paper_gas_compact",
                                    "-p", "dt:=0.001", "--duration", str(duration), "--out", f"{tmp}/r", "--quiet"],
                                   env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            frozen = False
            deadline = time.monotonic() + 600
            while run.poll() is None and time.monotonic() < deadline:
                if frozen_one and not frozen and "observing" in (frozen_one.stdout.readline()
                                                                 if frozen_one.poll() is None else ""):
                    frozen_one.send_signal(signal.SIGSTOP)
                    frozen = True
                time.sleep(0.05)
            run.communicate(timeout=60)
            stats = Path(tmp, "r", "run_stats.json")
            return json.loads(stats.read_text()).get("samples_per_s") if stats.is_file() else None
    finally:
        for p in obs:
            p.send_signal(signal.SIGCONT)
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--domain", type=int, default=170)
    ap.add_argument("--modes", default=",".join(MODES), help="the observers: slow, nospin, fast (frozen by SIGSTOP)")
    ap.add_argument("--observer-profile", help="a Fast DDS profile file for the observers' processes only")
    a = ap.parse_args()
    modes = tuple(a.modes.split(","))
    rates = {False: [], True: []}
    for rep in range(a.reps):
        for observed in (False, True):
            r = one(a.duration, a.domain + int(observed), observed, modes, a.observer_profile)
            rates[observed].append(r)
            print(f"[observers] run {rep + 1} {'observed' if observed else 'unobserved'}: {r} samples/s",
                  file=sys.stderr, flush=True)
    med = {k: statistics.median([x for x in v if x]) if any(v) else None for k, v in rates.items()}
    ratio = med[True] / med[False] if med[True] and med[False] else None
    print(json.dumps({"unobserved_samples_per_s": med[False], "observed_samples_per_s": med[True],
                      "ratio": ratio, "runs": {"unobserved": rates[False], "observed": rates[True]}}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
