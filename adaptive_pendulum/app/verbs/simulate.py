"""`simulate`: a scenario through the offline loop (no ROS): DIR/metrics.json and the run as a bag, DIR/bag."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ...bag import BagError
from ...bag.offline import write_run
from ...core.analysis import metrics
from ...core.errors import BadInput
from ...core.params.scenario import Scenario
from ...core.sim.experiment import Experiment
from ...graph import PENDULUM_PLANT
from ..options import overrides, scenario_options
from ..output import output_dir, write_json
from ..progress import bar
from ..report import table


def add_arguments(p) -> None:
    scenario_options(p)
    p.add_argument("--no-bag", action="store_true", help="do not write the run as a bag in DIR/bag")


def main(args, out: Path | None = None) -> int:
    sc = Scenario.load(args.scenario, overrides(args))
    if sc.node_values(PENDULUM_PLANT)["sync"] != "lockstep":
        raise BadInput("simulate runs the offline loop, which is lockstep; sync realtime needs the node graph (run)")
    ex = Experiment.from_scenario(sc)
    out = out or output_dir(args.out, sc.name, args.overwrite)
    for line in ex.schedule.discontinuities():
        print(f"warning: {line}", file=sys.stderr)
    t0 = time.perf_counter()
    run = ex.run()
    wall = time.perf_counter() - t0
    m = metrics.of_run(run)
    try:
        write_json(out / "metrics.json", m)
    except BadInput as exc:  # a full disk
        raise BadInput(f"{exc}; nothing kept (metrics.json is not there, and no bag was written)") from None
    print(table(m))
    print(f"{ex.n_samples} samples in {wall:.3f} s wall; wrote {out / 'metrics.json'}")
    if not getattr(args, "no_bag", False):  # the graph's bag format, so analyze/plot/replay serve both
        t0 = time.perf_counter()
        try:
            meta = write_run(run, sc, out / "bag", progress=bar("writing the bag", "topics"))
        except BagError as exc:  # a full disk: metrics.json is whole, the bag keeps its complete chunks
            raise BadInput(f"{exc}; kept {out / 'metrics.json'} (whole)") from None
        print(f"wrote {out / 'bag'} ({meta['message_count']} messages, {time.perf_counter() - t0:.2f} s)")
    return 1 if run.diverged_at is not None else 0
