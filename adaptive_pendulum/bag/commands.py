"""The bag subcommands of `adaptive-pendulum`: analyze, plot, compare, replay."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def cmd_analyze(args) -> int:
    from ..report import table
    from .analysis import load, metrics_of, setup_lines

    run = load(args.bag, salvage=args.salvage)
    m = metrics_of(run)
    if args.json:
        print(json.dumps(m, indent=2))
    else:
        print(table(m))
        print("\n".join(setup_lines(run)))
        p = run.parameters
        print(f"bag {run.path}: {run.samples_recorded} samples recorded; parameters of {len(p)} nodes: "
              + ", ".join(sorted(p)))
        for note in run.notes:
            print(note)
    return 1 if m.get("diverged_at_s") is not None else 0


def cmd_plot(args) -> int:
    from .analysis import load
    from .plots import plot_run

    run = load(args.bag, salvage=args.salvage)
    out = Path(args.out) if args.out else Path(args.bag) / "figures" if Path(args.bag).is_dir() else Path("figures")
    for f in plot_run(run, out):
        print(f)
    return 0


def cmd_compare(args) -> int:
    from .analysis import load
    from .plots import plot_compare

    runs = []
    for i, b in enumerate(args.bags):
        print(f"[{i + 1}/{len(args.bags)}] {b}", file=sys.stderr)
        runs.append(load(b, salvage=args.salvage))
    out = Path(args.out) if args.out else Path("figures")
    for f in plot_compare(runs, out):
        print(f)
    return 0


def cmd_replay(args) -> int:
    from ..nodes.bag_player import replay

    if args.rate < 0 or args.start_offset < 0:
        raise ValueError("--rate and --start-offset must not be negative")
    return replay(args.bag, rate=args.rate, topics=args.topics, start_offset=args.start_offset, loop=args.loop,
                  wait_for_subscribers=args.wait_for_subscribers)


def register(sub) -> None:
    a = sub.add_parser("analyze", help="convergence table (metrics.json) of a bag's run")
    a.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    a.add_argument("--json", action="store_true", help="print the metrics as JSON (simulate's metrics.json schema)")
    a.add_argument("--salvage", action="store_true", help="read the complete chunks of a truncated .mcap")
    a.set_defaults(func=cmd_analyze)
    p = sub.add_parser("plot", help="the paper's figures (PNG) of a bag's run")
    p.add_argument("bag")
    p.add_argument("--out", help="output directory (default: BAG/figures)")
    p.add_argument("--salvage", action="store_true", help="read the complete chunks of a truncated .mcap")
    p.set_defaults(func=cmd_plot)
    c = sub.add_parser("compare", help="overlay several runs (e.g. the four laws) on one figure")
    c.add_argument("bags", nargs="+", metavar="BAG")
    c.add_argument("--out", help="output directory (default: ./figures)")
    c.add_argument("--salvage", action="store_true", help="read the complete chunks of truncated .mcap files")
    c.set_defaults(func=cmd_compare)
    r = sub.add_parser("replay", help="republish a bag's topics with their recorded timing (publishes /clock)")
    r.add_argument("bag")
    r.add_argument("--rate", type=float, default=1.0, help="speed factor; 0 = as fast as possible (default 1)")
    r.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    r.add_argument("--start-offset", type=float, default=0.0, help="skip the first S simulated seconds")
    r.add_argument("--loop", action="store_true", help="start over at the end (until Ctrl-C)")
    r.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="wait (10 s at most) until every topic has N subscribers before the first message")
    r.set_defaults(func=cmd_replay)
