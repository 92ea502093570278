"""`plot`: the paper's figures (PNG) of a bag's run."""

from __future__ import annotations

import sys
from pathlib import Path

from ...bag.analysis import load
from ...bag.plots import plot_run
from ..options import remaps, topic_option
from ..progress import bar


def add_arguments(p) -> None:
    p.add_argument("bag")
    p.add_argument("--out", help="output directory (default: BAG/figures)")
    p.add_argument("--salvage", action="store_true", help="read the complete chunks of a truncated .mcap")
    topic_option(p)


def main(args) -> int:
    run = load(args.bag, salvage=args.salvage, remap=remaps(args), progress=bar("reading the bag", "B"))
    out = Path(args.out) if args.out else Path(args.bag) / "figures" if Path(args.bag).is_dir() else Path("figures")
    for f in plot_run(run, out):
        print(f)
    for note in run.notes:
        print(note, file=sys.stderr)
    return 0
