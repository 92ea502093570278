"""The lockstep graph through the project's bring-up: `adaptive-pendulum run --scenario ... [--no-record] [--composed]`.

Reads DIR/run_stats.json (samples/s, real-time factor, per-process CPU s and peak RSS). Skips cleanly while the
bring-up (or, for recorded runs, the mcap_recorder node) does not exist. `profile_composed` runs the composed
graph under cProfile to show where its Python time goes.
"""

from __future__ import annotations

import importlib.util
import json
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from floor import ros_env

CLI = [sys.executable, "-m", "adaptive_pendulum"]


def available() -> str | None:
    """None if `adaptive-pendulum run` exists, else why not."""
    out = subprocess.run(CLI + ["run", "--help"], capture_output=True, text=True)
    if out.returncode != 0 or "--composed" not in out.stdout:
        return "`adaptive-pendulum run` (bringup) not available: " + (out.stderr.strip().splitlines() or ["?"])[-1]
    return None


def recorder_available() -> str | None:
    if importlib.util.find_spec("adaptive_pendulum.nodes.mcap_recorder") is None:
        return "adaptive_pendulum/nodes/mcap_recorder.py does not exist yet"
    return None


def run_graph(scenario: str, duration: float, record: bool, composed: bool, domain: int, executor: str = "events",
              timeout: float = 1800.0, tree: str | None = None, env: dict | None = None,
              extra: list[str] | None = None) -> dict:
    """One `adaptive-pendulum run`; returns its run_stats.json plus what the bench derives from it.

    tree: another checkout of the project to run instead of this one (its package first on the path, also in
    every node process), for before/after figures measured side by side. env: variables on top of the run's
    environment (secure.py: the security-enabled libraries); extra: more `run` arguments (--secure KEYSTORE)."""
    env = {**ros_env(domain), **(env or {})}
    env["AP_EXECUTOR"] = executor
    if tree:
        env["PYTHONPATH"] = str(Path(tree).resolve())
    tmp = Path(tempfile.mkdtemp(prefix="graph_"))
    try:
        cmd = CLI + ["run", "--scenario", scenario, "--duration", str(duration), "--out", str(tmp / "out"), "--quiet"]
        cmd += ([] if record else ["--no-record"]) + (["--composed"] if composed else []) + (extra or [])
        t0 = time.perf_counter()
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=tree)
        wall = time.perf_counter() - t0
        stats_file = tmp / "out" / "run_stats.json"
        if not stats_file.exists():
            raise RuntimeError(f"graph run wrote no run_stats.json (exit {out.returncode}): "
                               f"{out.stderr.strip()[-600:]}")
        stats = json.loads(stats_file.read_text())
        bag = tmp / "out" / "bag"
        stats["bag_mb"] = sum(f.stat().st_size for f in bag.rglob("*") if f.is_file()) / 2**20 if bag.exists() else None
        metrics_file = tmp / "out" / "metrics.json"
        if metrics_file.exists():
            m = json.loads(metrics_file.read_text())
            stats["final_estimates"] = {k: v.get("final") for k, v in m.get("parameters", {}).items()}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if not stats.get("completed"):
        raise RuntimeError(f"graph run did not complete (exit {out.returncode}): {out.stderr.strip()[-600:]}")
    stats.update(exit_code=out.returncode, command_wall_s=wall, executor=executor,
                 layout="composed" if composed else "separate")
    return stats


# the composed graph under cProfile; its profile written at the node process's os._exit (nodes/process.py run_node)
PROFILED = """import cProfile, os, sys
from adaptive_pendulum.nodes import composed
profile, prof, real_exit = cProfile.Profile(), sys.argv[1], os._exit
def dump_and_exit(code):
    profile.disable()
    profile.dump_stats(prof)
    real_exit(code)
os._exit = dump_and_exit
sys.argv = ["composed"] + sys.argv[2:]
profile.enable()
composed.main()
"""


def profile_composed(scenario: str, duration: float, domain: int, top: int = 25) -> dict:
    """The composed graph (no recorder) under cProfile: functions by own time, and the run's samples/s."""
    from adaptive_pendulum.app.processes import ros_args
    from adaptive_pendulum.core.params.scenario import Scenario

    sc = Scenario.load(scenario, {"duration": duration})
    env = ros_env(domain)
    with tempfile.TemporaryDirectory(prefix="graph_prof_") as tmp:
        prof = f"{tmp}/prof"
        cmd = [sys.executable, "-c", PROFILED, prof]  # `-m cProfile` writes nothing: the node process ends in os._exit
        cmd += ros_args(sc, None, ["-p", "wait_for_nodes:=[\"\"]"])
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
        if out.returncode != 0 or not Path(prof).exists():
            raise RuntimeError(f"profiled composed run failed (exit {out.returncode}): {out.stderr.strip()[-600:]}")
        st = pstats.Stats(prof)
    rate = next((float(line.split("(")[1].split()[0]) for line in (out.stdout + out.stderr).splitlines()
                 if "run complete" in line), None)
    n = int(round(duration / sc.node_values("pendulum_plant")["dt"])) + 1
    rows = []
    for (file, line, func), (_, nc, tt, ct, _) in st.stats.items():
        rows.append({"function": f"{Path(file).name}:{line}({func})", "calls": nc, "own_s": tt, "cum_s": ct,
                     "own_us_per_sample": tt / n * 1e6})
    rows.sort(key=lambda r: -r["own_s"])
    return {"scenario": scenario, "duration_s": duration, "samples": n, "samples_per_s_under_profiler": rate,
            "total_own_s": sum(r["own_s"] for r in rows), "top": rows[:top]}
