"""`adaptive-pendulum`: simulate offline, run the distributed graph, reproduce the paper, tune gains, sweep them,
and analyse bags.

Errors: bad input (a scenario, a parameter, a bag, an option) is one line on stderr and exit code 2; anything
else is a bug and ends with its traceback (exit 1). A signal stops a run cleanly (exit 128 + the signal); a
closed pipe (`analyze | head`) ends quietly.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from datetime import datetime
from pathlib import Path

from .core.errors import BadInput

EXIT_BAD_INPUT = 2
DEFAULT_SCENARIO = "paper_gas_compact"
OUTPUTS = ("bag", "metrics.json", "run_stats.json", "figures", "claims.md", "claims.json", "tuned.yaml", "tuning.md",
           "tuning.json", "results.csv", "sweep.png")


def write_json(path: Path, doc) -> None:
    """JSON without NaN (a value that does not exist is null): a NaN here is a bug, and says so."""
    path.write_text(json.dumps(doc, indent=2, allow_nan=False))


def output_dir(out: str | None, stem: str, overwrite: bool = False) -> Path:
    """--out DIR (refused if it holds anything, unless --overwrite), or a new runs/<stem>-<date>-<time>/."""
    if out:
        path = Path(out)
        if path.exists() and not path.is_dir():
            raise BadInput(f"--out {path} exists and is not a directory")
        if path.is_dir() and any(path.iterdir()):
            if not overwrite:
                raise BadInput(f"--out {path} exists already: choose another --out, or give --overwrite")
            for name in OUTPUTS:
                p = path / name
                if p.is_dir():
                    shutil.rmtree(p)
                elif p.exists():
                    p.unlink()
    else:
        base = Path("runs") / f"{Path(stem).stem}-{datetime.now():%Y%m%d-%H%M%S}"
        path, i = base, 1
        while path.exists():
            i += 1
            path = base.with_name(f"{base.name}-{i}")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot create the output directory {path}: {exc.strerror}") from None
    return path


def _overrides(args) -> dict:
    from .core.scenario import parse_overrides

    values = parse_overrides(getattr(args, "param", None))
    if getattr(args, "duration", None) is not None:
        values["duration"] = float(args.duration)
    if getattr(args, "sync", None):
        values["sync"] = args.sync
    return values


def cmd_simulate(args, out: Path | None = None) -> int:
    from .core import metrics
    from .core.experiment import Experiment
    from .core.scenario import Scenario
    from .report import table

    sc = Scenario.load(args.scenario, _overrides(args))
    if sc.node_values("pendulum_plant")["sync"] != "lockstep":
        raise BadInput("simulate runs the offline loop, which is lockstep; sync realtime needs the node graph (run)")
    ex = Experiment.from_scenario(sc)
    out = out or output_dir(args.out, sc.name, args.overwrite)
    for line in ex.schedule.discontinuities():
        print(f"warning: {line}", file=sys.stderr)
    t0 = time.perf_counter()
    run = ex.run()
    wall = time.perf_counter() - t0
    m = metrics.of_run(run)
    write_json(out / "metrics.json", m)
    print(table(m))
    print(f"{ex.n_samples} samples in {wall:.3f} s wall; wrote {out / 'metrics.json'}")
    if not getattr(args, "no_bag", False):  # the graph's bag format, so analyze/plot/replay serve both
        from .bag.offline import write_run

        t0 = time.perf_counter()
        meta = write_run(run, sc, out / "bag")
        print(f"wrote {out / 'bag'} ({meta['message_count']} messages, {time.perf_counter() - t0:.2f} s)")
    return 1 if run.diverged_at is not None else 0


def cmd_excitation(args) -> int:
    """(50) of the scenario's trajectory for its law, before running it."""
    from .core.excitation import excitation
    from .core.experiment import Experiment
    from .core.scenario import Scenario

    sc = Scenario.load(args.scenario, _overrides(args))
    ex = Experiment.from_scenario(sc)
    t0, t1 = args.start, ex.duration if args.end is None else args.end
    if not 0.0 <= t0 < t1 <= ex.duration:
        raise BadInput(f"--from {t0:g} --to {t1:g}: need 0 <= from < to <= the duration {ex.duration:g} s")
    found = excitation(ex, t0, t1)
    if args.json:
        print(json.dumps({"scenario": sc.name, "law": ex.law.name, "window": [t0, t1], "groups": found}, indent=2))
        return 0
    print(f"(50) int W_d^T W_d dt over {t0:g} .. {t1:g} s: {sc.name}, law {ex.law.name}")
    for g in found:
        eig = ", ".join(f"{v:.3g}" for v in g["eigenvalues"])
        missing = g["of"] - g["rank"]
        print(f"  {g['parameters']} [{', '.join(g['labels'])}]: rank {g['rank']} of {g['of']}, eigenvalues [{eig}]: "
              + ("persistently exciting" if not missing else
                 f"not persistently exciting ({missing} direction{'s' if missing > 1 else ''} never excited)"))
    return 0


def cmd_run(args, out: Path | None = None) -> int:
    from .bringup import Bringup
    from .core.scenario import Scenario

    sc = Scenario.load(args.scenario, _overrides(args))
    live = _live_args(args)
    nodes = [n for n in (args.nodes or "").split(",") if n] or None
    secure = Path(args.secure) if getattr(args, "secure", None) else None
    bringup = Bringup(sc, out, record=not args.no_record, composed=args.composed, namespace=args.namespace,
                      quiet=args.quiet, nodes=nodes, live=live, secure=secure)  # bad input refused here, before --out
    bringup.out = out or output_dir(args.out, sc.name, args.overwrite)
    return bringup.run()


def _live_args(args) -> list[str] | None:
    """--live: the live view's ROS arguments, once its port is known to be free (a port in use is bad input)."""
    if not getattr(args, "live", False):
        return None
    import socket

    from .core.parameters import BY_NAME

    for option, name, value in (("--live-port", "port", args.live_port), ("--live-max-hz", "max_hz", args.live_max_hz)):
        reason = BY_NAME[name].check(BY_NAME[name].coerce(value))
        if reason:
            raise BadInput(f"{option}: {reason}")
    if args.live_port:
        with socket.socket() as s:
            try:
                s.bind((BY_NAME["address"].default, args.live_port))
            except OSError as exc:
                raise BadInput(f"--live-port {args.live_port}: {exc.strerror.lower()}") from None
    print(f"live view: ws://{BY_NAME['address'].default}:{args.live_port or '<any free port>'} "
          "(Foxglove or Lichtblick: open a Foxglove WebSocket connection; layout config/foxglove_layout.json)",
          file=sys.stderr, flush=True)
    return ["-p", f"port:={args.live_port}", "-p", f"max_hz:={float(args.live_max_hz)}"]


def cmd_paper(args) -> int:
    """Figs. 5-8 end to end: every paper scenario, then the claims table, metrics, bags and figures."""
    from . import claims
    from .bag.analysis import load
    from .bag.plots import plot_compare, plot_run

    root = output_dir(args.out, "paper", args.overwrite)
    names = args.scenarios or claims.PAPER_SCENARIOS
    results = {}
    for i, name in enumerate(names):
        print(f"== [{i + 1}/{len(names)}] {name}", file=sys.stderr, flush=True)
        sub = argparse.Namespace(scenario=name, duration=args.duration, param=args.param, no_record=False,
                                 composed=args.composed, namespace=None, quiet=False, no_bag=False, nodes=None)
        out = output_dir(str(root / name), name, overwrite=True)
        code = cmd_simulate(sub, out) if args.offline else cmd_run(sub, out)
        if code != 0:
            print(f"adaptive-pendulum paper: {name} failed (exit code {code})", file=sys.stderr)
            return code
        results[name] = json.loads((out / "metrics.json").read_text())
    found = claims.check(results)
    if set(results) == set(claims.PAPER_SCENARIOS) and not args.duration and not args.param:
        print("== the claims that need further runs (offline core)", file=sys.stderr, flush=True)
        found += claims.check_more()
    text = claims.table(found)
    (root / "claims.md").write_text(text + "\n")
    write_json(root / "claims.json", [c.as_dict() for c in found])
    runs = {n: load(root / n / "bag", quiet=True) for n in results}
    figures = [f for n, r in runs.items() for f in plot_run(r, root / n / "figures")]
    laws = [runs[n] for n in claims.PAPER_SCENARIOS[:4] if n in runs]
    if len(laws) > 1:
        figures += plot_compare(laws, root / "figures")
    print(text)
    changed = [c.id for c in found if c.holds is not None and c.documented is not None and c.holds != c.documented]
    held = sum(c.holds is True for c in found)
    print(f"{held} of {len(found)} claims hold, {sum(c.holds is False for c in found)} do not (findings, README)"
          + (f"; DIFFERENT FROM THE DOCUMENTED RESULT: {', '.join(changed)}" if changed else ""))
    print(f"wrote {root}/claims.md, metrics, bags and {len(figures)} figures under {root}")
    return 1 if changed else 0


def cmd_tune(args) -> int:
    """Per-parameter gains for one fast rate (core/tuner.py): DIR/tuned.yaml, DIR/tuning.md, DIR/tuning.json."""
    from .core.experiment import Experiment
    from .core.scenario import Scenario
    from .core.tuner import tune

    sc = Scenario.load(args.scenario, _overrides(args))
    ex = Experiment.from_scenario(sc)
    if args.generations < 0 or args.population < 2:
        raise BadInput("--generations must not be negative and --population at least 2")
    out = output_dir(args.out, f"tune-{sc.name}", args.overwrite)
    t0 = time.perf_counter()

    def progress(i, n, best):
        print(f"\r[tune] generation {i}/{n}: slowest {best.slowest:.3f} s, spread {best.spread:.2f} "
              f"({time.perf_counter() - t0:.0f} s)", end="", file=sys.stderr, flush=True)

    result = tune(ex, generations=args.generations, population=args.population, seed=args.seed, progress=progress)
    print(file=sys.stderr)
    table = result.table()
    how = " ".join(["--scenario", args.scenario] + [f"-p {p}" for p in args.param or []]
                   + [f"--generations {args.generations} --population {args.population} --seed {args.seed}"])
    header = f"tuned by `adaptive-pendulum tune {how}` ({result.law}, {result.gain_parameter}); before/after:"
    (out / "tuned.yaml").write_text(sc.to_yaml({result.gain_parameter: result.after_gains},
                                               header + "\n" + table.split("\n\n")[1]))
    (out / "tuning.md").write_text(f"# {sc.name}: {header}\n\n{table}\n")
    write_json(out / "tuning.json", result.as_dict())
    print(table)
    print(f"wrote {out / 'tuned.yaml'} (run it: adaptive-pendulum simulate --scenario {out / 'tuned.yaml'}), "
          f"{out / 'tuning.md'}, {out / 'tuning.json'}")
    return 0


class ProgressBar:
    """A one-line progress bar on stderr: [#####-----] done/total points, elapsed and remaining wall time."""

    def __init__(self, what: str, width: int = 30):
        self.what, self.width, self.t0 = what, width, time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        frac = done / total if total else 1.0
        elapsed = time.perf_counter() - self.t0
        left = f", {elapsed / frac - elapsed:.0f} s left" if 0 < frac < 1 else ""
        bar = "#" * int(round(frac * self.width))
        print(f"\r[{bar:<{self.width}}] {done}/{total} {self.what}, {elapsed:.1f} s{left}   ", end="",
              file=sys.stderr, flush=True)
        if done >= total:
            print(file=sys.stderr)


def cmd_sweep(args) -> int:
    """The cartesian product of --grid axes: DIR/results.csv (grid values, every metric), DIR/sweep.png."""
    import csv

    from .bag.plots import plot_sweep
    from .core import sweep
    from .core.scenario import Scenario

    if args.workers is not None and args.workers < 1:
        raise BadInput("--workers must be at least 1")
    if args.workers is not None and args.scheduler:
        raise BadInput("give --workers (a local Dask cluster) or --scheduler (a running one), not both")
    sc = Scenario.load(args.scenario, _overrides(args))
    axes = [sweep.parse_axis(g) for g in args.grid]
    points = sweep.grid_points(sc, axes)
    out = output_dir(args.out, f"sweep-{sc.name}", args.overwrite)
    connection = None
    if args.workers or args.scheduler:
        from .cluster import connect, evaluate

        connection = connect(args.workers, args.scheduler)
    engine = (f"Dask scheduler {args.scheduler}" if args.scheduler else
              f"Dask LocalCluster of {args.workers} processes" if args.workers else "in-process, batched")
    shape = " x ".join(f"{a.label} ({len(a.values)} values)" for a in axes)
    print(f"sweep of {sc.name}: {len(points)} points, {shape}, {engine}", file=sys.stderr)
    bar = ProgressBar("points")
    t0 = time.perf_counter()
    if connection is not None:
        flat, _ = evaluate(sc, points, progress=bar, connection=connection)
    else:
        flat = [sweep.flatten(m) for m in sweep.evaluate(sc, points, progress=bar)]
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


def cmd_analyze(args) -> int:
    from .bag.analysis import load, metrics_of, setup_lines
    from .report import table

    run = load(args.bag, salvage=args.salvage)
    m = metrics_of(run)
    if args.json:
        print(json.dumps(m, indent=2, allow_nan=False))
    else:
        print(table(m))
        print("\n".join(setup_lines(run)))
        p = run.parameters
        print(f"bag {run.path}: {run.samples_recorded} complete samples; parameters of {len(p)} nodes: "
              + ", ".join(sorted(p)))
        for note in run.notes:
            print(note)
    return 1 if m.get("diverged_at_s") is not None else 0


def cmd_plot(args) -> int:
    from .bag.analysis import load
    from .bag.plots import plot_run

    run = load(args.bag, salvage=args.salvage)
    out = Path(args.out) if args.out else Path(args.bag) / "figures" if Path(args.bag).is_dir() else Path("figures")
    for f in plot_run(run, out):
        print(f)
    for note in run.notes:
        print(note, file=sys.stderr)
    return 0


def cmd_compare(args) -> int:
    from .bag.analysis import load
    from .bag.plots import plot_compare

    runs = []
    for i, b in enumerate(args.bags):
        print(f"[{i + 1}/{len(args.bags)}] {b}", file=sys.stderr)
        runs.append(load(b, salvage=args.salvage))
        for note in runs[-1].notes:
            print(f"  {note}", file=sys.stderr)
    out = Path(args.out) if args.out else Path("figures")
    for f in plot_compare(runs, out):
        print(f)
    return 0


def cmd_replay(args) -> int:
    from .nodes.bag_player import replay

    if args.rate < 0 or args.start_offset < 0:
        raise BadInput("--rate and --start-offset must not be negative")
    live = _live_args(args)
    if live is None:
        return replay(args.bag, rate=args.rate, topics=args.topics, start_offset=args.start_offset, loop=args.loop,
                      wait_for_subscribers=args.wait_for_subscribers)
    import signal
    import subprocess

    from .graph import LIVE_VIEW, module

    view = subprocess.Popen([sys.executable, "-m", module(LIVE_VIEW), "--ros-args", *live])
    try:  # the player waits (10 s at most) for the live view on /parameter_events: they carry the true values
        code = replay(args.bag, rate=args.rate, topics=args.topics, start_offset=args.start_offset, loop=args.loop,
                      wait_for_subscribers=args.wait_for_subscribers, wait_for_topics=["/parameter_events"])
    finally:
        if view.poll() is None:
            view.send_signal(signal.SIGINT)
        try:
            view.wait(timeout=5)
        except subprocess.TimeoutExpired:
            view.kill()
            view.wait()
    return code or (view.returncode if view.returncode not in (0, -signal.SIGINT) else 0)


def cmd_parameters(args) -> int:
    from .docs import parameter_table, topic_table

    print(topic_table() if args.topics else parameter_table(args.node))
    return 0


def cmd_policy(args) -> int:
    """The SROS2 policy of the graph in a namespace (#22), for `ros2 security generate_artifacts -p`."""
    from .security import check_namespace, policy_xml

    text = policy_xml(check_namespace(args.namespace))
    if args.out:
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def _scenario_options(p, outputs: bool = True) -> None:
    p.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help=f"scenario name in config/ or a parameter file (default {DEFAULT_SCENARIO})")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE",
                   help="a parameter on top of the scenario, ROS syntax and YAML typing (repeatable)")
    if not outputs:
        return
    p.add_argument("--out", help="output directory (default: a new runs/<scenario>-<date>-<time>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of a run already in --out")


def _live_options(p) -> None:
    p.add_argument("--live", action="store_true",
                   help="serve the topics to Foxglove / Lichtblick (Foxglove WebSocket, nodes/live_view.py)")
    p.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                   help="the live view's TCP port (default 8765; 0: any free port)")
    p.add_argument("--live-max-hz", type=float, default=50.0, metavar="HZ",
                   help="at most this many messages per second per topic to the clients (default 50; live: "
                        "`ros2 param set /live_view max_hz`)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="adaptive-pendulum", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a scenario offline (no ROS) and write DIR/metrics.json and DIR/bag")
    _scenario_options(s)
    s.add_argument("--no-bag", action="store_true", help="do not write the run as a bag in DIR/bag")
    s.set_defaults(func=cmd_simulate)
    x = sub.add_parser("excitation", help="persistent excitation (50) of a scenario's trajectory for its law")
    _scenario_options(x, outputs=False)
    x.add_argument("--from", dest="start", type=float, default=0.0, help="window start t0 in s (default 0)")
    x.add_argument("--to", dest="end", type=float, help="window end t0 + rho in s (default: the duration)")
    x.add_argument("--json", action="store_true", help="print the eigenvalues as JSON")
    x.set_defaults(func=cmd_excitation)
    r = sub.add_parser("run", help="run a scenario through the distributed ROS 2 nodes and write DIR/metrics.json")
    _scenario_options(r)
    r.add_argument("--no-record", action="store_true", help="do not start the MCAP recorder (no bag, no metrics)")
    r.add_argument("--sync", choices=("lockstep", "realtime"),
                   help="lockstep (default: the offline numbers) or realtime (the plant ticks on the wall clock)")
    r.add_argument("--composed", action="store_true", help="all nodes in one process on one executor")
    r.add_argument("--namespace", help="ROS namespace of this experiment (e.g. /exp2), for runs side by side")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--nodes", metavar="A,B,...",
                   help="only these nodes on this host (graph nodes and mcap_recorder; default: all); the others run "
                        "on another host (README: Across machines)")
    r.add_argument("--secure", metavar="KEYSTORE",
                   help="DDS Security (SROS2, Enforce): every node in its enclave /adaptive_pendulum/<node> of this "
                        "keystore; refused where the middleware has no security (README: Integrity and secure mode)")
    _live_options(r)
    r.set_defaults(func=cmd_run)
    pp = sub.add_parser("paper", help="the paper's experiments (Figs. 5-8) end to end: runs, the claims of Sections "
                        "IV-VI, figures (exit 1 if a claim's result differs from the documented one)")
    pp.add_argument("--out", help="output directory (default: a new runs/paper-<date>-<time>/)")
    pp.add_argument("--overwrite", action="store_true", help="replace the outputs of a run already in --out")
    pp.add_argument("--offline", action="store_true",
                    help="the offline core instead of the node graph (seconds, not minutes)")
    pp.add_argument("--composed", action="store_true", help="the node graph in one process (faster)")
    pp.add_argument("--duration", type=float, help="simulated seconds per scenario (default: 12)")
    pp.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE", help="a parameter for every scenario")
    pp.add_argument("--scenarios", nargs="+", help="a subset of the paper scenarios")
    pp.set_defaults(func=cmd_paper)
    tu = sub.add_parser("tune", help="per-parameter gains so that every parameter converges at one fast rate: "
                        "DIR/tuned.yaml (a scenario file), DIR/tuning.md (before/after)")
    _scenario_options(tu)
    tu.add_argument("--generations", type=int, default=40, help="refinement generations at most (default 40)")
    tu.add_argument("--population", type=int, default=16, help="gain sets simulated per generation (default 16)")
    tu.add_argument("--seed", type=int, default=0, help="the refinement's random seed (default 0)")
    tu.set_defaults(func=cmd_tune)
    sw = sub.add_parser("sweep", help="the cartesian product of --grid axes: DIR/results.csv (every metric of every "
                        "point), DIR/sweep.png; in-process, on a local Dask cluster or on a running one")
    _scenario_options(sw)
    sw.add_argument("--grid", action="append", required=True, metavar="NAME=V1,V2,...",
                    help="a grid axis: a parameter (NAME[i]: one element of an array) and its values (repeatable)")
    sw.add_argument("--workers", type=int, help="run on a Dask LocalCluster of this many worker processes")
    sw.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask cluster of this scheduler")
    sw.set_defaults(func=cmd_sweep)
    a = sub.add_parser("analyze", help="convergence table (metrics.json) of a bag's run")
    a.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    a.add_argument("--json", action="store_true", help="print the metrics as JSON (simulate's metrics.json schema)")
    a.add_argument("--salvage", action="store_true", help="read the complete chunks of a truncated .mcap")
    a.set_defaults(func=cmd_analyze)
    pl = sub.add_parser("plot", help="the paper's figures (PNG) of a bag's run")
    pl.add_argument("bag")
    pl.add_argument("--out", help="output directory (default: BAG/figures)")
    pl.add_argument("--salvage", action="store_true", help="read the complete chunks of a truncated .mcap")
    pl.set_defaults(func=cmd_plot)
    c = sub.add_parser("compare", help="overlay several runs (e.g. the four laws) on one figure")
    c.add_argument("bags", nargs="+", metavar="BAG")
    c.add_argument("--out", help="output directory (default: ./figures)")
    c.add_argument("--salvage", action="store_true", help="read the complete chunks of truncated .mcap files")
    c.set_defaults(func=cmd_compare)
    rp = sub.add_parser("replay", help="republish a bag's topics with their recorded timing (publishes /clock)")
    rp.add_argument("bag")
    rp.add_argument("--rate", type=float, default=1.0, help="speed factor; 0 = as fast as possible (default 1)")
    rp.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    rp.add_argument("--start-offset", type=float, default=0.0, help="skip the first S simulated seconds")
    rp.add_argument("--loop", action="store_true", help="start over at the end (until Ctrl-C)")
    rp.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                    help="wait (10 s at most) until every topic has N subscribers before the first message")
    _live_options(rp)
    rp.set_defaults(func=cmd_replay)
    t = sub.add_parser("parameters", help="print the nodes' parameters (or topics) as a markdown table")
    t.add_argument("--node", help="only this node's parameters")
    t.add_argument("--topics", action="store_true", help="the topic table instead")
    t.set_defaults(func=cmd_parameters)
    po = sub.add_parser("policy", help="the SROS2 policy of the graph (config/security/policy.xml for /) in a "
                        "namespace, to make a keystore for `run --secure` (doc/secure.md)")
    po.add_argument("--namespace", help="the namespace of the runs (default /)")
    po.add_argument("-o", "--out", help="write it to this file (default: stdout)")
    po.set_defaults(func=cmd_policy)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except BadInput as exc:
        print(f"adaptive-pendulum {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader went away (`analyze | head`): end quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"adaptive-pendulum {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
