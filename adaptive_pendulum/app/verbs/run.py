"""`run`: a scenario through the distributed ROS 2 nodes (app/bringup.py): DIR/metrics.json, DIR/bag."""

from __future__ import annotations

from pathlib import Path

from ...core import memory
from ...core.params.build import sample_count
from ...core.params.scenario import Scenario
from ...graph import PENDULUM_PLANT
from ..bringup import Bringup
from ..options import live_args, live_options, overrides, scenario_options
from ..output import output_dir


def add_arguments(p) -> None:
    scenario_options(p)
    p.add_argument("--no-record", action="store_true", help="do not start the MCAP recorder (no bag, no metrics)")
    p.add_argument("--sync", choices=("lockstep", "realtime"),
                   help="lockstep (default: the offline numbers) or realtime (the plant ticks on the wall clock)")
    p.add_argument("--composed", action="store_true", help="all nodes in one process on one executor")
    p.add_argument("--namespace", help="ROS namespace of this experiment (e.g. /exp2), for runs side by side")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--nodes", metavar="A,B,...",
                   help="only these nodes on this host (graph nodes and mcap_recorder; default: all); the others run "
                        "on another host (doc/across-machines.md)")
    p.add_argument("--secure", metavar="KEYSTORE",
                   help="DDS Security (SROS2, Enforce): every node in its enclave /adaptive_pendulum/<node> of this "
                        "keystore; refused where the middleware has no security (doc/integrity.md)")
    live_options(p)


def main(args, out: Path | None = None) -> int:
    sc = Scenario.load(args.scenario, overrides(args))
    live = live_args(args)
    nodes = [n for n in (args.nodes or "").split(",") if n] or None
    secure = Path(args.secure) if getattr(args, "secure", None) else None
    bringup = Bringup(sc, out, record=not args.no_record, composed=args.composed, namespace=args.namespace,
                      quiet=args.quiet, nodes=nodes, live=live, secure=secure)  # bad input refused here, before --out
    if bringup.record:  # the run ends with the analysis of its bag: a plan whose arrays cannot fit is refused now
        pv = sc.node_values(PENDULUM_PLANT)
        memory.check_plan(sample_count(pv["duration"], pv["dt"]), pv["dt"], pv["duration"],
                          memory.ANALYSIS_BYTES_PER_SAMPLE, "the run (its analysis at the end)")
    bringup.out = out or output_dir(args.out, sc.name, args.overwrite)
    return bringup.run()
