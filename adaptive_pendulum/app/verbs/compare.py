"""`compare`: several runs (e.g. the four laws) overlaid on one figure."""

from __future__ import annotations

import sys
from pathlib import Path

from ...bag.analysis import load
from ...bag.plots import plot_compare
from ..options import remaps, topic_option
from ..progress import bar


def add_arguments(p) -> None:
    p.add_argument("bags", nargs="+", metavar="BAG")
    p.add_argument("--out", help="output directory (default: ./figures)")
    p.add_argument("--salvage", action="store_true", help="read the complete chunks of truncated .mcap files")
    topic_option(p)


def main(args) -> int:
    runs, remap = [], remaps(args)
    for i, b in enumerate(args.bags):
        runs.append(load(b, salvage=args.salvage, remap=remap, progress=bar(f"[{i + 1}/{len(args.bags)}] {b}", "B")))
        for note in runs[-1].notes:
            print(f"  {note}", file=sys.stderr)
    out = Path(args.out) if args.out else Path("figures")
    for f in plot_compare(runs, out):
        print(f)
    return 0
