"""`sweep`: the cartesian product of --grid axes: DIR/results.csv (grid values, every metric), DIR/sweep.png."""

from __future__ import annotations

import csv
import json
import sys
import time

from ...bag.plots import plot_sweep
from ...core.errors import BadInput
from ...core.params.scenario import Scenario
from ...core.sim import cluster, sweep
from ..bringup import Bringup
from ..options import overrides, scenario_options
from ..output import output_dir
from ..progress import bar


def add_arguments(p) -> None:
    scenario_options(p)
    p.add_argument("--grid", action="append", required=True, metavar="NAME=V1,V2,...",
                   help="a grid axis: a parameter (NAME[i]: one element of an array) and its values (repeatable)")
    p.add_argument("--workers", type=int, help="run on a Dask LocalCluster of this many worker processes")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask cluster of this scheduler")
    p.add_argument("--graph", action="store_true",
                   help="run every point through the node graph, one graph for all (managed nodes): DIR/point_NNN/")


def main(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise BadInput("--workers must be at least 1")
    if args.workers is not None and args.scheduler:
        raise BadInput("give --workers (a local Dask cluster) or --scheduler (a running one), not both")
    if args.graph and (args.workers is not None or args.scheduler):
        raise BadInput("--graph runs the points through the node graph: not with --workers or --scheduler")
    sc = Scenario.load(args.scenario, overrides(args))
    axes = [sweep.parse_axis(g) for g in args.grid]
    points = sweep.grid_points(sc, axes)
    out = output_dir(args.out, f"sweep-{sc.name}", args.overwrite)
    connection = cluster.connect(args.workers, args.scheduler) if args.workers or args.scheduler else None
    engine = ("through the node graph, one graph for every point" if args.graph else
              f"Dask scheduler {args.scheduler}" if args.scheduler else
              f"Dask LocalCluster of {args.workers} processes" if args.workers else "in-process, batched")
    shape = " x ".join(f"{a.label} ({len(a.values)} values)" for a in axes)
    print(f"sweep of {sc.name}: {len(points)} points, {shape}, {engine}", file=sys.stderr)
    progress = bar("sweep", "points")
    t0 = time.perf_counter()
    if args.graph:
        flat = through_graph(sc, points, out)
    elif connection is not None:
        flat, _ = cluster.evaluate(sc, points, progress=progress, connection=connection)
    else:
        flat = [sweep.flatten(m) for m in sweep.evaluate(sc, points, progress=progress)]
    wall = time.perf_counter() - t0
    rows = [{**p["grid"], **row} for p, row in zip(points, flat)]
    names = sweep.columns(rows)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=names, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else (json.dumps(r[k]) if isinstance(r[k], list) else r[k])
                        for k in names})
    fig = plot_sweep(rows, axes, out / "sweep.png")
    diverged = sum(r.get("diverged_at_s") is not None for r in rows)
    print(f"{len(points)} points in {wall:.2f} s wall ({len(points) / wall:.1f} points/s), {diverged} diverged; "
          f"wrote {out / 'results.csv'}" + (f", {fig}" if fig else " (no figure for more than 2 grid axes)"))
    return 0


def through_graph(sc: Scenario, points: list[dict], out) -> list[dict]:
    """Every point an experiment of one running graph (Bringup.run_many, #25): each its bag and metrics.json under
    DIR/point_NNN/, its row from that metrics.json (equal to the in-process row: the graph equals the offline run)."""
    plan = [(sweep.scenario_of(sc, p), out / f"point_{i:03d}") for i, p in enumerate(points)]
    for _, d in plan:
        d.mkdir(parents=True, exist_ok=True)
    codes = Bringup(plan[0][0], plan[0][1], quiet=True).run_many(plan)
    rows = []
    for i, ((_, d), p) in enumerate(zip(plan, points)):
        metrics = d / "metrics.json"
        if not metrics.exists():
            code = codes[i] if i < len(codes) else "not run"
            point = ", ".join(f"{k}={v}" for k, v in p["grid"].items())
            raise BadInput(f"sweep --graph: point {point}: no metrics.json (exit code {code}; see {d}/run_stats.json)")
        m = json.loads(metrics.read_text())
        m.pop("timing", None)  # how the graph ran (in each point's metrics.json): not a column of the in-process rows
        rows.append(sweep.flatten(m))
        print(f"point {i + 1}/{len(points)}: {d}", file=sys.stderr, flush=True)
    return rows
