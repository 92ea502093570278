"""Benchmark of `adaptive-pendulum sweep`'s engines on one 64-point grid: points per second and overhead per point.

    python bench/sweep.py                     # paper_gas_neural, 12 s at 0.1 ms, gamma[1] x gamma[3], 8 x 8
    python bench/sweep.py --duration 4 --reps 1

Engines: in-process (core.sweep.evaluate, numba's threads over the cores), a Dask LocalCluster of 2 single-threaded
worker processes (`--workers 2`), and a running Dask scheduler with 2 worker processes started here
(`--scheduler`). Overhead per point = (wall - ideal) / points, ideal = the points' single-thread compute time
(in this process with one numba thread, measured in each repetition beside the engines) over the 2 cores;
medians over the repetitions. The cluster's start-up (and the workers' first import) is timed apart.
Writes bench/sweep_results.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from adaptive_pendulum.core.sim import sweep  # noqa: E402
from adaptive_pendulum.core.params.scenario import Scenario  # noqa: E402

CORES = 2


def grid(duration: float):
    sc = Scenario.load("paper_gas_neural", {"duration": duration})
    axes = [sweep.parse_axis("gas_neural.gamma[1]=1,2,3,4,5,6,8,10"),
            sweep.parse_axis("gas_neural.gamma[3]=20,30,40,50,60,70,80,100")]
    return sc, sweep.grid_points(sc, axes)


def in_process(sc, points) -> float:
    t0 = time.perf_counter()
    sweep.evaluate(sc, points)
    return time.perf_counter() - t0


def single_thread(sc, points) -> float:
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return in_process(sc, points)
    finally:
        numba.set_num_threads(n)


def dask_engine(sc, points, *, workers=None, scheduler=None) -> tuple[float, float, dict]:
    from adaptive_pendulum.core.sim import cluster

    t0 = time.perf_counter()
    conn = cluster.connect(workers, scheduler)
    conn[0].run(lambda: __import__("adaptive_pendulum.core.sim.experiment"))  # import (and load numba's cache) first
    start = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, info = cluster.evaluate(sc, points, connection=conn)
    return time.perf_counter() - t0, start, info


def start_scheduler(tmp: Path) -> tuple[str, list[subprocess.Popen]]:
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]))
    f = tmp / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(f)], env=env, stderr=subprocess.DEVNULL)]
    while not f.exists():
        time.sleep(0.1)
    address = json.loads(f.read_text())["address"]
    for _ in range(2):
        procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--host",
                                       "127.0.0.1"], env=env, stderr=subprocess.DEVNULL))
    from distributed import Client

    with Client(address) as c:
        c.wait_for_workers(2, timeout=60)
    return address, procs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--reps", type=int, default=2)
    a = ap.parse_args()
    sc, points = grid(a.duration)
    n = len(points)
    sweep.evaluate(sc, points[:2])  # warm numba's cache in this process
    res = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "load": os.getloadavg()},
           "points": n,
           "duration": a.duration, "ideal_s": [], "engines": {}}
    with tempfile.TemporaryDirectory() as tmp:
        address, procs = start_scheduler(Path(tmp))
        try:
            for rep in range(a.reps):  # interleaved: the ideal is measured beside the engines of its repetition
                ideal = single_thread(sc, points) / CORES
                res["ideal_s"].append(ideal)
                runs = {"in-process": (in_process(sc, points), 0.0, {}),
                        "LocalCluster, 2 workers": dask_engine(sc, points, workers=2),
                        "scheduler, 2 workers": dask_engine(sc, points, scheduler=address)}
                for name, (wall, start, info) in runs.items():
                    res["engines"].setdefault(name, []).append({"wall_s": wall, "startup_s": start, "ideal_s": ideal,
                                                                "overhead_per_point_ms": 1e3 * (wall - ideal) / n,
                                                                **info})
                print(f"rep {rep + 1}: " + ", ".join(f"{k} {v[0]:.2f} s" for k, v in runs.items()), file=sys.stderr)
        finally:
            for p in procs[::-1]:
                p.terminate()
                p.wait(timeout=20)
    med = statistics.median
    ideal = med(res["ideal_s"])
    print(f"{n} points, paper_gas_neural {a.duration:g} s at 0.1 ms, {a.reps} interleaved repetitions (medians); "
          f"ideal (single-thread compute / {CORES} cores) {ideal:.2f} s = {n / ideal:.1f} points/s; load average "
          f"{os.getloadavg()[0]:.1f}")
    print("| engine | wall (s) | points/s | overhead per point (ms) | start-up (s) |")
    print("|---|---|---|---|---|")
    res["median"] = {}
    for name, reps in res["engines"].items():
        wall, start = med(r["wall_s"] for r in reps), med(r["startup_s"] for r in reps)
        over = med(r["overhead_per_point_ms"] for r in reps)
        res["median"][name] = {"wall_s": wall, "points_per_s": n / wall, "startup_s": start,
                               "overhead_per_point_ms": over}
        print(f"| {name} | {wall:.2f} | {n / wall:.1f} | {over:.0f} | {start:.1f} |")
    (HERE / "sweep_results.json").write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
