"""`adaptive-pendulum`: simulate offline, run the distributed graph, and analyse bags."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

EXIT_BAD_INPUT = 2
DEFAULT_SCENARIO = "paper_gas_compact"


def _out_dir(args) -> Path:
    out = Path(args.out) if args.out else Path("runs") / Path(args.scenario).stem
    out.mkdir(parents=True, exist_ok=True)
    return out


def _overrides(args) -> dict:
    return {"duration": float(args.duration)} if getattr(args, "duration", None) is not None else {}


def cmd_simulate(args) -> int:
    from .core import metrics
    from .core.experiment import Experiment
    from .core.scenario import Scenario
    from .report import table

    sc = Scenario.load(args.scenario, _overrides(args))
    ex = Experiment.from_scenario(sc)
    t0 = time.perf_counter()
    run = ex.run()
    wall = time.perf_counter() - t0
    m = metrics.of_run(run)
    out = _out_dir(args)
    (out / "metrics.json").write_text(json.dumps(m, indent=2))
    print(table(m))
    print(f"{ex.n_samples} samples in {wall:.3f} s wall; wrote {out / 'metrics.json'}")
    if not getattr(args, "no_bag", False):  # the graph's bag format, so analyze/plot/replay serve both
        from .bag.offline import write_run

        t0 = time.perf_counter()
        meta = write_run(run, sc, out / "bag")
        print(f"wrote {out / 'bag'} ({meta['message_count']} messages, {time.perf_counter() - t0:.2f} s)")
    return 1 if run.diverged_at is not None else 0


def cmd_run(args) -> int:
    from .bringup import Bringup

    out = _out_dir(args)
    return Bringup(args.scenario, out, args.duration, record=not args.no_record, composed=args.composed,
                   namespace=args.namespace, quiet=args.quiet).run()


def cmd_paper(args) -> int:
    """Figs. 5-8 end to end: every paper scenario, then the claims table, metrics, bags and figures."""
    from . import claims

    root = Path(args.out or "runs/paper")
    results = {}
    for i, name in enumerate(args.scenarios or claims.PAPER_SCENARIOS):
        print(f"== [{i + 1}/{len(args.scenarios or claims.PAPER_SCENARIOS)}] {name}", file=sys.stderr, flush=True)
        sub = argparse.Namespace(scenario=name, duration=args.duration, out=str(root / name), no_record=False,
                                 composed=args.composed, namespace=None, quiet=False)
        code = cmd_simulate(sub) if args.offline else cmd_run(sub)
        if code != 0:
            print(f"adaptive-pendulum paper: {name} failed (exit code {code})", file=sys.stderr)
            return code
        results[name] = json.loads((root / name / "metrics.json").read_text())
    found = claims.check(results)
    text = claims.table(found)
    (root / "claims.md").write_text(text + "\n")
    (root / "claims.json").write_text(json.dumps([c.__dict__ for c in found], indent=2))
    try:
        from .bag.analysis import load
        from .bag.plots import plot_compare, plot_run
    except ImportError:
        figures = []
    else:
        runs = {n: load(root / n / "bag", quiet=True) for n in results}
        figures = [f for n, r in runs.items() for f in plot_run(r, root / n / "figures")]
        laws = [runs[n] for n in claims.PAPER_SCENARIOS[:4] if n in runs]
        if len(laws) > 1:
            figures += plot_compare(laws, root / "figures")
    print(text)
    print(f"wrote {root}/claims.md, metrics, bags and {len(figures)} figures under {root}")
    return 0 if all(c.holds is not False for c in found) else 1


def cmd_parameters(args) -> int:
    from .docs import parameter_table, topic_table

    print(topic_table() if args.topics else parameter_table(args.node))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="adaptive-pendulum", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a scenario offline (no ROS) and write DIR/metrics.json")
    s.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"scenario name in config/ or a YAML file (default {DEFAULT_SCENARIO})")
    s.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    s.add_argument("--out", help="output directory (default: runs/<scenario>)")
    s.add_argument("--no-bag", action="store_true", help="do not write the run as a bag in DIR/bag")
    s.set_defaults(func=cmd_simulate)
    r = sub.add_parser("run", help="run a scenario through the distributed ROS 2 nodes and write DIR/metrics.json")
    r.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"scenario name in config/ or a YAML file (default {DEFAULT_SCENARIO})")
    r.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    r.add_argument("--out", help="output directory (default: runs/<scenario>)")
    r.add_argument("--no-record", action="store_true", help="do not start the MCAP recorder (no bag, no metrics)")
    r.add_argument("--composed", action="store_true", help="all nodes in one process on one executor")
    r.add_argument("--namespace", help="ROS namespace of this experiment (e.g. /exp2), for runs side by side")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_run)
    pp = sub.add_parser("paper", help="the paper's experiments (Figs. 5-8) end to end: runs, claims table, figures")
    pp.add_argument("--out", help="output directory (default: runs/paper)")
    pp.add_argument("--offline", action="store_true", help="the offline core instead of the node graph (seconds, not minutes)")
    pp.add_argument("--composed", action="store_true", help="the node graph in one process (faster)")
    pp.add_argument("--duration", type=float, help="simulated seconds per scenario (default: 12)")
    pp.add_argument("--scenarios", nargs="+", help="a subset of the paper scenarios")
    pp.set_defaults(func=cmd_paper)
    t = sub.add_parser("parameters", help="print the nodes' parameters (or topics) as a markdown table")
    t.add_argument("--node", help="only this node's parameters")
    t.add_argument("--topics", action="store_true", help="the topic table instead")
    t.set_defaults(func=cmd_parameters)
    try:  # analyze, plot, compare, replay (MCAP bags)
        from .bag.commands import register
    except ImportError:
        pass
    else:
        register(sub)
    return p


def main(argv=None) -> int:
    from .core.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, ValueError, OSError) as exc:
        print(f"adaptive-pendulum {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"adaptive-pendulum {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
