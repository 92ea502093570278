"""`plot`: the paper's figures (PNG) of a bag's run."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ...bag.analysis import load
from ...bag.plots import plot_run
from ...core.errors import BadInput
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
    t0 = time.time()
    try:
        files = plot_run(run, out)
    except BadInput as exc:  # a full disk: the figures written before it are whole (written, then renamed)
        kept = sorted(str(p) for p in out.glob("*.png") if p.stat().st_mtime >= t0 - 1) if out.is_dir() else []
        raise BadInput(f"{exc}; kept {', '.join(kept) if kept else 'no figure'}") from None
    for f in files:
        print(f)
    for note in run.notes:
        print(note, file=sys.stderr)
    return 0
