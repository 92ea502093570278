"""`robustness`: the study of doc/robustness.md: every law x condition x modification through the sweep engines,
its findings, tables (DIR/robustness.md), rows (DIR/robustness.json) and figures (DIR/figures/)."""

from __future__ import annotations

import sys
import time

from ...core.errors import BadInput
from ...paper import robustness
from .. import robustness_figures
from ..options import output_options
from ..output import output_dir, write_json
from ..progress import bar


def add_arguments(p) -> None:
    output_options(p)
    p.add_argument("--quick", action="store_true",
                   help="a subset of the cells and a 40 s drift window (what the test suite runs)")
    p.add_argument("--workers", type=int, help="run on a Dask LocalCluster of this many worker processes")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask cluster of this scheduler")
    p.add_argument("--no-figures", action="store_true", help="tables and findings only")


def main(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise BadInput("--workers must be at least 1")
    if args.workers is not None and args.scheduler:
        raise BadInput("give --workers (a local Dask cluster) or --scheduler (a running one), not both")
    out = output_dir(args.out, "robustness", args.overwrite)
    secs = robustness.sections(quick=args.quick)
    cells = sum(len(s.points) for s in secs)
    engine = (f"Dask scheduler {args.scheduler}" if args.scheduler else
              f"Dask LocalCluster of {args.workers} processes" if args.workers else "in-process, batched")
    print(f"robustness study: {cells} cells in {len(secs)} sections ("
          + ", ".join(f"{s.name} {len(s.points)}" for s in secs) + f"), {engine}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    rows = robustness.evaluate(secs, workers=args.workers, scheduler=args.scheduler,
                               progress=bar("robustness", "cells"))
    wall = time.perf_counter() - t0
    found = robustness.findings(rows)
    text = robustness.report(rows, found)
    (out / "robustness.md").write_text(text + "\n")
    write_json(out / "robustness.json", {"rows": rows, "findings": [c.as_dict() for c in found],
                                         "wall_s": wall, "quick": args.quick})
    figures = [] if args.no_figures else robustness_figures.plot_all(rows, out / "figures")
    print(robustness.findings_table(found))
    changed = [c.id for c in found if c.holds is not None and c.documented is not None and c.holds != c.documented]
    print(f"{cells} cells in {wall:.1f} s wall; {sum(c.holds is True for c in found)} of {len(found)} findings "
          "hold" + (f"; DIFFERENT FROM THE DOCUMENTED RESULT: {', '.join(changed)}" if changed else ""))
    print(f"wrote {out / 'robustness.md'}, {out / 'robustness.json'}" + (f" and {len(figures)} figures"
                                                                          if figures else ""))
    return 1 if changed else 0
