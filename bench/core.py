"""Offline core: Experiment.run() per law (first call and warm), against the hand-written baselines; sweeps.

Timings of run() are measured in a fresh process per law (`--child`), so "first call" is what a user sees
(numba loads its cached kernels from disk); "compile" is the first call with an empty numba cache.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))

LAWS = {"craig": "paper_craig", "gas_compact": "paper_gas_compact", "gas_neural": "paper_gas_neural",
        "delta": "paper_delta"}
SCALING_DURATIONS = (1.0, 4.0, 12.0, 48.0)


def _child(scenario: str, reps: int, durations: list[float]) -> dict:
    t0 = time.perf_counter()
    from adaptive_pendulum.core.analysis import metrics
    from adaptive_pendulum.core.sim.experiment import Experiment
    from adaptive_pendulum.core.params.scenario import Scenario
    t1 = time.perf_counter()
    ex = Experiment.from_scenario(Scenario.load(scenario))
    t2 = time.perf_counter()
    ex.run()
    t3 = time.perf_counter()
    warm = []
    for _ in range(reps):
        a = time.perf_counter()
        run = ex.run()
        warm.append(time.perf_counter() - a)
    a = time.perf_counter()
    metrics.of_run(run)
    t_metrics = time.perf_counter() - a
    out = {"scenario": scenario, "samples": ex.n_samples, "import_s": t1 - t0, "setup_s": t2 - t1,
           "first_run_s": t3 - t2, "warm_run_s": statistics.median(warm), "warm_min_s": min(warm), "warm_runs_s": warm,
           "metrics_s": t_metrics, "samples_per_s": ex.n_samples / statistics.median(warm), "scaling": []}
    for d in durations:
        exd = Experiment.from_scenario(Scenario.load(scenario, {"duration": d}))
        times = []
        for _ in range(reps):
            a = time.perf_counter()
            exd.run()
            times.append(time.perf_counter() - a)
        out["scaling"].append({"duration_s": d, "samples": exd.n_samples, "run_s": statistics.median(times),
                               "min_s": min(times), "samples_per_s": exd.n_samples / statistics.median(times),
                               "samples_per_s_best": exd.n_samples / min(times)})
    return out


def _spawn(scenario: str, reps: int, durations=(), cache_dir: str | None = None) -> dict:
    env = dict(os.environ)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    cmd = [sys.executable, str(HERE), "--child", scenario, str(reps)] + [str(d) for d in durations]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    if out.returncode != 0:
        raise RuntimeError(f"core bench child {scenario} failed: {out.stderr[-800:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def baselines(reps: int, core_estimates=None) -> dict:
    import numpy as np

    import baseline
    from adaptive_pendulum.core.sim.experiment import Experiment
    from adaptive_pendulum.core.params.scenario import Scenario

    core = Experiment.from_scenario(Scenario.load("paper_gas_compact")).run()
    res = {}
    times = []
    for _ in range(reps):
        a = time.perf_counter()
        t, x, pi = baseline.numpy_loop()
        times.append(time.perf_counter() - a)
    res["numpy_loop"] = {"run_s": statistics.median(times), "samples_per_s": t.size / statistics.median(times),
                         "max_abs_diff_estimates": float(np.abs(pi - core.estimates).max()),
                         "max_abs_diff_state": float(np.abs(x - core.state).max()), "final_estimates": pi[-1].tolist()}
    times = []
    for _ in range(reps):
        a = time.perf_counter()
        t, x, pi, nfev = baseline.solve_ivp_loop()
        times.append(time.perf_counter() - a)
    res["solve_ivp_rk45"] = {"run_s": statistics.median(times), "samples_per_s": t.size / statistics.median(times),
                             "nfev": int(nfev), "max_abs_diff_estimates": float(np.abs(pi - core.estimates).max()),
                             "max_abs_diff_state": float(np.abs(x - core.state).max()),
                             "final_estimates": pi[-1].tolist(),
                             "note": "continuous closed loop (no ZOH): agrees to O(dt) only"}
    res["core_final_estimates"] = core.estimates[-1].tolist()
    return res


def sweep_bench(runs: int, reps: int) -> dict:
    """runs/s of sweep() (batched, all cores) against the same runs one by one (run() + metrics)."""
    import numpy as np

    from adaptive_pendulum.core.analysis import metrics
    from adaptive_pendulum.core.sim.experiment import Experiment
    from adaptive_pendulum.core.params.scenario import Scenario
    from adaptive_pendulum.core.sim.sweep import chunk_size, sweep

    ex = Experiment.from_scenario(Scenario.load("paper_gas_compact"))
    rng = np.random.default_rng(0)
    gains = (np.array([2.0, 2.0, 4.0, 20.0]) * rng.uniform(0.5, 2.0, (runs, 4))).tolist()
    inits = (np.array([1.0, 1.0, 0.8, 0.8]) * rng.uniform(0.5, 1.5, (runs, 4))).tolist()
    sweep(ex, gains=gains[:2], initial_estimates=inits[:2])  # warm
    batched, single = [], []
    for _ in range(reps):
        a = time.perf_counter()
        sweep(ex, gains=gains, initial_estimates=inits)
        batched.append(time.perf_counter() - a)
        a = time.perf_counter()
        for g, p in zip(gains, inits):
            exi = Experiment.from_scenario(Scenario.load("paper_gas_compact",
                                                         {"gas_compact.gamma": g, "initial_estimates": p}))
            metrics.of_run(exi.run())
        single.append(time.perf_counter() - a)
    b, s = statistics.median(batched), statistics.median(single)
    return {"scenario": "paper_gas_compact", "runs": runs, "chunk": chunk_size(ex), "sweep_s": b, "one_by_one_s": s,
            "sweep_runs_per_s": runs / b, "one_by_one_runs_per_s": runs / s, "speedup": s / b,
            "chunk_log_mb": chunk_size(ex) * ex.n_samples * (ex.law.estimates.size + 6) * 8 / 2**20}


def measure(quick: bool = False, scaling: bool = True) -> dict:
    reps = 3 if quick else 5
    res = {"laws": {}}
    with tempfile.TemporaryDirectory(prefix="numba_cold_") as cold:
        res["compile_cold_cache"] = _spawn("paper_gas_compact", 1, cache_dir=cold)
    for law, scenario in LAWS.items():
        durs = SCALING_DURATIONS if scaling and law == "gas_compact" else ()
        res["laws"][law] = _spawn(scenario, reps, durs)
    res["baseline"] = baselines(1 if quick else 3)
    res["sweep"] = sweep_bench(8 if quick else 32, 1 if quick else 3)
    return res


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "--child":
        print(json.dumps(_child(sys.argv[2], int(sys.argv[3]), [float(d) for d in sys.argv[4:]])))
    else:
        print(json.dumps(measure(quick="--quick" in sys.argv), indent=2))
