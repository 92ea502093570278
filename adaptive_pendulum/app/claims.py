"""One experiment per namespace (#19): a run refuses to start beside another one, naming it; a part of the graph
(`run --nodes`, "Across machines") is not a rival but joins the run of the part with the plant."""

from __future__ import annotations

import sys
import time
from typing import Callable

from ..core.errors import BadInput
from ..graph import PENDULUM_PLANT
from .watcher import ReportWatcher

JOIN_WAIT_S = 120.0  # a part without the plant: how long it waits for the plant's part to claim the namespace


def claim_line(c: dict, namespace: str | None) -> str:
    started = time.strftime("%H:%M:%S", time.localtime(int(c.get("started_ns", 0)) / 1e9))
    return (f"another experiment is running in namespace {namespace or '/'}: run {c.get('run')} (adaptive-pendulum "
            f"run, pid {c.get('pid')} on {c.get('host')}, started {started}); give --namespace, or another "
            "ROS_DOMAIN_ID")


def refuse_rivals(watcher: ReportWatcher, nodes: list[str], namespace: str | None) -> None:
    """Before any process: an older run's claim, or graph nodes of ours already running, is one line (BadInput)."""
    rival = watcher.rival()
    if rival is not None:
        raise BadInput(claim_line(rival, namespace))
    running = watcher.running_nodes()
    if running and PENDULUM_PLANT in nodes:  # a part without the plant: the others may run here already
        mine = [n for n in running if n.rsplit("/", 1)[-1] in nodes]
        if mine:
            raise BadInput(f"graph nodes are already running in namespace {namespace or '/'}: {', '.join(mine)} "
                           "(a by-hand graph or another run); stop them, or give --namespace")


def join(watcher: ReportWatcher, namespace: str | None, quiet: bool, stopped: Callable[[], bool]) -> str:
    """A part without the plant waits for the claim of the part with it and takes its run id (its nodes' reports
    then count as the plant's run's own); the run id, or BadInput when none comes or two do."""
    until, said = time.monotonic() + JOIN_WAIT_S, False
    while not (sides := watcher.plant_side()):
        if time.monotonic() > until or stopped():
            raise BadInput(f"no run with {PENDULUM_PLANT} in namespace {namespace or '/'} within {JOIN_WAIT_S:g} s: "
                           "start the plant's part (adaptive-pendulum run --nodes ...)")
        if not said and not quiet:
            print(f"waiting for the part with {PENDULUM_PLANT} (run --nodes on another host)", file=sys.stderr,
                  flush=True)
            said = True
        time.sleep(0.1)
    if len(sides) > 1:
        raise BadInput(f"{len(sides)} runs with {PENDULUM_PLANT} in namespace {namespace or '/'}: give --namespace")
    run_id = str(sides[0]["run"])
    watcher.new_run(run_id)
    if not quiet:
        print(f"joining run {run_id} (pid {sides[0].get('pid')} on {sides[0].get('host')})", file=sys.stderr,
              flush=True)
    return run_id
