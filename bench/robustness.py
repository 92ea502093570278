"""Issue 24's costs, measured side by side in one run: the real conditions and the robust modifications per sample,
in the offline core's kernel and on the nodes' per-sample paths, against the plain law; and the whole study by the
command doc/robustness.md gives.

    python bench/robustness.py                       # kernels and node paths (a few minutes)
    python bench/robustness.py --study               # and `adaptive-pendulum robustness` (in process)
    python bench/robustness.py --study --workers 2   # and on a Dask LocalCluster of 2 workers

Configurations are interleaved within each repetition and the medians compared; times are the process's CPU time
(time.process_time, numba on one thread), which a shared machine's load disturbs far less than wall time (the load
is printed). Writes bench/robustness_results.json.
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

import numpy as np  # noqa: E402

from adaptive_pendulum.core.params.scenario import Scenario  # noqa: E402
from adaptive_pendulum.core.sim.experiment import Experiment  # noqa: E402

NOISE = {"noise.angle_std": 1e-3, "noise.velocity_std": 1e-3}
CORE = {  # name: overrides on the law's paper scenario
    "plain": {},
    "noise (generator)": {**NOISE, "noise.acceleration": "true"},
    "noise + filtered acceleration": NOISE,
    "saturation": {"saturation.torque": [80.0, 100.0]},
    "sine gravity (RK4, 10 substeps)": {"pendulum.gravity_model": "sine"},
    "sigma": {"robust.modification": "sigma"},
    "e_mod": {"robust.modification": "e_mod"},
    "projection": {"robust.modification": "projection"},
    "dead_zone": {"robust.modification": "dead_zone"},
}


def core(laws, duration: float, reps: int) -> dict:
    """CPU ns per sample of Experiment.run() (the numba closed loop, one run, one thread) per configuration and
    law."""
    import numba

    numba.set_num_threads(1)
    exps = {(law, name): Experiment.from_scenario(Scenario.load(f"paper_{law}", {"duration": duration, **over}))
            for law in laws for name, over in CORE.items()}
    for ex in exps.values():
        ex.run()  # compile / load the cache
    times = {key: [] for key in exps}
    for _ in range(reps):
        for key, ex in exps.items():
            t0 = time.process_time()
            ex.run()
            times[key].append(time.process_time() - t0)
    out = {}
    for law in laws:
        n = exps[(law, "plain")].n_samples
        base, best = statistics.median(times[(law, "plain")]), min(times[(law, "plain")])
        out[law] = {name: {"ns_per_sample": 1e9 * statistics.median(times[(law, name)]) / n,
                           "ns_per_sample_best": 1e9 * min(times[(law, name)]) / n,
                           "ratio": statistics.median(times[(law, name)]) / base,
                           "ratio_best": min(times[(law, name)]) / best} for name in CORE}
    return out


PLAIN = "plant: acceleration + step (the node before #24)"


def node_paths(reps: int, samples: int = 20000) -> dict:
    """us per call of what the nodes run per sample: the plant's step (plain: Plant.acceleration + Plant.step, as
    the node did before #24; PlantConditions.step, its path now, with the conditions off and on) and the feedforward
    stepper with and without a modification."""
    from adaptive_pendulum.core.model.conditions import Conditions, PlantConditions
    from adaptive_pendulum.core.model.pendulum import Pendulum
    from adaptive_pendulum.core.model.plant import Plant
    from adaptive_pendulum.core.sim.feedforward import Feedforward
    from adaptive_pendulum.graph import FEEDFORWARD_CONTROLLER

    plant = Plant(Pendulum(), 1e-4)
    x, u = np.array([0.1, 1.0, 0.0, 0.0]), np.array([1.0, 2.0])

    def plain():
        for _ in range(samples):
            plant.acceleration(x, u), plant.step(x, u)

    def with_conditions(cond):
        pc = PlantConditions(cond, plant)
        pc.start(x)

        def go():
            for k in range(samples):
                pc.step(k, x, u)
        return go

    def feedforward(mod):
        values = Scenario.load("paper_gas_compact", {"robust.modification": mod}).node_values(FEEDFORWARD_CONTROLLER)
        ff = Feedforward(values)
        d = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 48.0])

        def go():
            for k in range(samples):
                ff.step(k, d, x)
        return go

    cases = {PLAIN: plain,
             "plant: PlantConditions.step, conditions off": with_conditions(Conditions()),
             "plant: PlantConditions.step, noise + filtered acceleration": with_conditions(Conditions(1e-3, 1e-3)),
             "plant: PlantConditions.step, sine gravity (RK4)": with_conditions(Conditions(gravity_model="sine")),
             "feedforward: Feedforward.step, none": feedforward("none"),
             "feedforward: Feedforward.step, e_mod": feedforward("e_mod"),
             "feedforward: Feedforward.step, projection": feedforward("projection")}
    for go in cases.values():
        go()
    times = {name: [] for name in cases}
    for _ in range(reps):
        for name, go in cases.items():
            t0 = time.process_time()
            go()
            times[name].append(time.process_time() - t0)
    med = {name: statistics.median(v) / samples * 1e6 for name, v in times.items()}
    best = {name: min(v) / samples * 1e6 for name, v in times.items()}
    base = {"plant": PLAIN, "feedforward": "feedforward: Feedforward.step, none"}
    ref = {name: base[name.split(":")[0]] for name in med}
    return {name: {"us_per_sample": v, "us_per_sample_best": best[name], "ratio": v / med[ref[name]],
                   "ratio_best": best[name] / best[ref[name]]} for name, v in med.items()}


def study(workers: int | None, quick: bool = False) -> dict:
    """`adaptive-pendulum robustness` as doc/robustness.md gives it, timed from outside (start-up included), with the
    CPU time it and its worker processes used."""
    import resource

    cmd = [sys.executable, "-m", "adaptive_pendulum", "robustness", "--no-figures"] + (["--quick"] if quick else [])
    if workers:
        cmd += ["--workers", str(workers)]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]))
        t0 = time.perf_counter()
        r = subprocess.run(cmd + ["--out", tmp], env=env, capture_output=True, text=True, timeout=7200)
        wall = time.perf_counter() - t0
        doc = json.loads((Path(tmp) / "robustness.json").read_text()) if r.returncode in (0, 1) else {}
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime + cpu1.ru_stime) - (cpu0.ru_utime + cpu0.ru_stime)
    return {"command": " ".join(cmd[1:]), "exit": r.returncode, "wall_s": wall, "study_s": doc.get("wall_s"),
            "cpu_s": cpu, "load": os.getloadavg(),
            "cells": len(doc.get("rows", [])),
            "tail": r.stdout.strip().splitlines()[-2:] if r.stdout else r.stderr[-500:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--duration", type=float, default=4.0, help="simulated s per core run")
    ap.add_argument("--laws", default="craig,gas_neural")
    ap.add_argument("--study", action="store_true", help="also time the whole study")
    ap.add_argument("--workers", type=int, help="the study on a Dask LocalCluster of this many workers")
    ap.add_argument("--quick", action="store_true", help="the study's --quick subset")
    ap.add_argument("--no-kernels", action="store_true", help="only the study")
    a = ap.parse_args()
    res = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "load_before": os.getloadavg()}}
    if not a.no_kernels:
        res["core"] = core(a.laws.split(","), a.duration, a.reps)
        res["node"] = node_paths(a.reps)
    if a.study:
        res["study"] = study(None, a.quick)
        if a.workers:
            res["study_workers"] = study(a.workers, a.quick)
    res["machine"]["load_after"] = os.getloadavg()
    (HERE / "robustness_results.json").write_text(json.dumps(res, indent=2))
    print(f"load {res['machine']['load_before'][0]:.1f} -> {res['machine']['load_after'][0]:.1f} on "
          f"{res['machine']['cpus']} cpus")
    for law, rows in res.get("core", {}).items():
        print(f"\ncore, {law}, {a.duration:g} s at 0.1 ms (Experiment.run, CPU time, medians of {a.reps}):")
        for name, r in rows.items():
            print(f"  {name:<36} {r['ns_per_sample']:8.0f} ns/sample  {r['ratio']:5.2f}x plain   (best of "
                  f"{a.reps}: {r['ns_per_sample_best']:6.0f} ns, {r['ratio_best']:5.2f}x)")
    print("\nnode paths, per sample (Python call included; CPU time):" if "node" in res else "")
    for name, r in res.get("node", {}).items():
        print(f"  {name:<60} {r['us_per_sample']:7.2f} us  {r['ratio']:5.2f}x   "
              f"(best {r['us_per_sample_best']:6.2f} us, {r['ratio_best']:5.2f}x)")
    for key in ("study", "study_workers"):
        if key in res:
            s = res[key]
            print(f"\n{s['command']}: exit {s['exit']}, {s['cells']} cells, {s['wall_s']:.0f} s wall "
                  f"({s['study_s'] or 0:.0f} s in the study), {s['cpu_s']:.0f} CPU s, load {s['load'][0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
