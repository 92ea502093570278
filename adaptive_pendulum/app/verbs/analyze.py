"""`analyze`: the convergence table (metrics.json) of a bag's run, rebuilt from the bag alone."""

from __future__ import annotations

import json

from ...bag.analysis import load, metrics_of, setup_lines
from ..options import remaps, topic_option
from ..progress import bar
from ..report import table


def add_arguments(p) -> None:
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON (simulate's metrics.json schema)")
    p.add_argument("--salvage", action="store_true", help="read the complete chunks of a truncated .mcap")
    topic_option(p)


def main(args) -> int:
    run = load(args.bag, salvage=args.salvage, remap=remaps(args), progress=bar("reading the bag", "B"))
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
