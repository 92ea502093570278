"""Issue 25: the start-up cost per experiment, a fresh graph per experiment against one graph for all.

N short experiments (paper_gas_compact, 1 ms, --duration S) two ways, interleaved per repetition:
  fresh   N `adaptive-pendulum run` commands, one after the other (five processes started per experiment)
  managed one `adaptive-pendulum sweep --graph` of the same N points (the processes start once; between two
          experiments deactivate, cleanup, set, configure, activate: Bringup.run_many)
Per experiment: wall seconds; the ratio fresh / managed; and the per-experiment start-up cost (wall minus the
plant's own run time, from each run_stats.json). Also `paper --duration S` through the graph end to end (the five
paper scenarios on one graph). Writes bench/managed_results.json.

    .venv/bin/python bench/managed.py --experiments 4 --duration 0.5 --reps 2
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def env(domain: int) -> dict:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "PYTHONPATH": str(ROOT)}


def cli(args: list[str], domain: int) -> float:
    t0 = time.perf_counter()
    p = subprocess.run([PY, "-m", "adaptive_pendulum", *args], env=env(domain), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"bench/managed.py: {' '.join(args[:2])} failed (exit {p.returncode}): {p.stderr[-1500:]}")
    return wall


def run_walls(out: Path) -> list[float]:
    """The plant's own wall time of each experiment (run_stats.json wall_s) under out."""
    return [json.loads(f.read_text())["wall_s"] for f in sorted(out.rglob("run_stats.json"))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiments", type=int, default=4)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--domain", type=int, default=170)
    ap.add_argument("--no-paper", action="store_true", help="skip `paper` through the graph")
    a = ap.parse_args()
    gammas = [str(1.0 + i) for i in range(a.experiments)]
    base = ["--scenario", "paper_gas_compact", "--duration", str(a.duration), "-p", "dt:=0.001"]
    res: dict = {"fresh": [], "managed": [], "fresh_setup": [], "managed_setup": []}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(a.reps):
            out = Path(tmp) / f"fresh{rep}"
            wall = sum(cli(["run", *base, "-p", f"gas_compact.gamma:=[{g}, 5.0, 10.0, 1.0]", "--out",
                            str(out / g)], a.domain) for g in gammas)
            res["fresh"].append(wall / a.experiments)
            res["fresh_setup"].append((wall - sum(run_walls(out))) / a.experiments)
            out = Path(tmp) / f"managed{rep}"
            wall = cli(["sweep", *base, "--grid", f"gas_compact.gamma[0]={','.join(gammas)}", "--graph", "--out",
                        str(out)], a.domain + 1)
            res["managed"].append(wall / a.experiments)
            res["managed_setup"].append((wall - sum(run_walls(out))) / a.experiments)
            print(f"rep {rep + 1}: per experiment fresh {res['fresh'][-1]:.2f} s, one graph {res['managed'][-1]:.2f} s",
                  file=sys.stderr, flush=True)
        if not a.no_paper:
            res["paper_s"] = cli(["paper", "--duration", str(a.duration), "--out", str(Path(tmp) / "paper")],
                                 a.domain + 2)
    med = {k: statistics.median(v) for k, v in res.items() if isinstance(v, list)}
    print(f"{a.experiments} experiments of {a.duration:g} s at 1 ms, median of {a.reps}:")
    print(f"  per experiment, wall:            fresh graph {med['fresh']:.2f} s, one graph {med['managed']:.2f} s "
          f"({med['fresh'] / med['managed']:.2f}x)")
    print(f"  per experiment, beyond its run:  fresh graph {med['fresh_setup']:.2f} s, one graph "
          f"{med['managed_setup']:.2f} s ({med['fresh_setup'] / max(med['managed_setup'], 1e-9):.2f}x)")
    if "paper_s" in res:
        print(f"  paper --duration {a.duration:g} through one graph (five scenarios, claims, figures): "
              f"{res['paper_s']:.1f} s")
    (ROOT / "bench" / "managed_results.json").write_text(json.dumps({"args": vars(a), **res, "median": med},
                                                                    indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
