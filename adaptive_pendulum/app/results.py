"""What `adaptive-pendulum run` writes at the end (app/bringup.py): DIR/metrics.json from the bag (for the part
that ran, with `stopped_early` when it ended early), DIR/run_stats.json (how the run ended, held torques,
unexpected publishers, stalls, overload, refused parameter sets, and per process: exit code, CPU seconds, peak
RSS), and the exit code."""

from __future__ import annotations

import sys

from ..bag import BagError
from ..core.errors import BadInput
from ..bag.analysis import metrics_from_bag
from ..bag.reader import Bag
from ..core.params import build as config
from ..graph import PENDULUM_PLANT
from ..wire import status
from .output import bag_kept, error_line, write_all
from .processes import Proc
from .report import table
from .watcher import ReportWatcher

def final_in_bag(b) -> status.Report | None:
    """The plant's end-of-run report as the recorder stored it: a short run (a composed one especially) can
    end before this process's watcher has matched the plant's diagnostics, and the report is gone with the
    plant; the recorder waits for it before it closes the bag."""
    if not b.record or not (b.out / "bag" / "metadata.yaml").is_file():
        return None
    try:
        reports = Bag(b.out / "bag", ["diagnostics"]).reports()
    except (BagError, OSError):
        return None
    return next((r for r in reversed(reports) if r.kind == status.RUN and r.node == PENDULUM_PLANT
                 and r.values.get("run") in (None, b.run_id)
                 and r.values.get("state") in status.FINAL), None)


def finish(b, plant: Proc | None, watcher: ReportWatcher, wall: float) -> int:
    pv = b.sc.node_values(PENDULUM_PLANT)
    n = config.sample_count(pv["duration"], pv["dt"])
    final = watcher.final()
    if final is None and b.record:
        stored = final_in_bag(b)
        if stored is not None:
            final = stored.values
            if not b.quiet:
                print(f"[{PENDULUM_PLANT}] {stored.message} (from the bag)", file=sys.stderr, flush=True)
    final = final or {}
    completed = final.get("state") == status.COMPLETE and b.stop_reason is None
    failed = [p for p in b.procs if p.returncode not in (0, None)]
    for p in failed:
        last = next((line for line in reversed(p.lines) if line.strip()), "")
        print(f"{p.name} failed ({p.how()}): {last}", file=sys.stderr)
    m, bag = None, b.out / "bag"
    problems = [f"{p.name}: {error_line(p)}" for p in failed if p.returncode == 2]  # bad input, a full disk
    cut, kept = bag_kept(bag, b.record, said=bool(problems))
    if b.record:
        try:
            m = metrics_from_bag(bag, salvage=cut)
        except BagError as exc:
            print(f"no metrics.json: {exc}", file=sys.stderr)
    stopped = None
    if not completed:
        at = (m or {}).get("stopped_early", {}) or {}
        reason = b.stop_reason or final.get("reason") or (f"{PENDULUM_PLANT} {plant.how()}" if plant else
                                                             f"no end-of-run report from {PENDULUM_PLANT}")
        stopped = {"at_s": at.get("at_s", round((final.get("completed", 1) - 1) * pv["dt"], 9)), "reason": reason}
    stats = {"scenario": b.sc.name, "samples": n, "dt": pv["dt"], "duration": pv["duration"], "wall_s": wall,
             "composed": b.composed, "recorded": b.record, "completed": completed, "nodes": b.nodes,
             "state": final.get("state"), "stopped_early": stopped, "diverged_at_s": final.get("diverged_at_s"),
             "samples_per_s": final.get("samples_per_s"), "real_time_factor": final.get("real_time_factor"),
             "held": final.get("held") or {}, "held_first_s": final.get("held_first_s") or {},
             "intruders": final.get("intruders") or {}, "intruders_first_s": final.get("intruders_first_s") or {},
             "timing": final.get("timing"),
             "refused_parameters": watcher.refused(), "run_id": b.run_id,
             "other_runs_reports": dict(watcher.foreign),
             "stalls": final.get("stalls"), "overload": final.get("overload"),
             "processes": {p.name: {"pid": p.popen.pid if p.popen else None, "exit_code": p.returncode,
                                    "cpu_s": p.cpu_s, "peak_rss_mb": p.peak_rss_mb} for p in b.procs}}
    stats["cpu_s_per_sim_s"] = sum(p.cpu_s for p in b.procs) / pv["duration"]
    problems += write_all([(b.out / "run_stats.json", stats)], kept)
    if m is not None:
        if stopped is not None and m.get("diverged_at_s") is None:
            m["stopped_early"] = stopped
        problems += write_all([(b.out / "metrics.json", m)], kept)
    if problems:  # a full disk: one line naming what failed and what is kept
        raise BadInput("; ".join(problems) + "; kept " + (", ".join(kept) or "nothing"))
    if m is not None:
        if not b.quiet:
            print(table(m))
        print(f"wrote {b.out / 'metrics.json'} and {b.out / 'bag'}", file=sys.stderr)
    elif not b.record and completed:
        print("not recorded (--no-record): no metrics.json", file=sys.stderr)
    rate = final.get("samples_per_s")
    print(f"run_stats: {b.out / 'run_stats.json'}" + (f"; {rate:.0f} samples/s" if rate else ""),
          file=sys.stderr)
    if b.signum is not None:
        return 128 + b.signum
    if b.refused:  # a node refused its configuration: bad input
        return 2
    return 0 if completed and not failed else 1
