"""A graph node ends with its run (#20): when the plant reports that the run is over (complete, stopped, diverged
or failed) on diagnostics, the trajectory generator and the controllers end too, so that a graph started by hand
(`ros2 run` for each node) leaves nothing running. Only the plant of the node's own namespace and run counts."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray

from ..core.sync import gains
from ..graph import PD_CONTROLLER, PENDULUM_PLANT
from ..wire import qos, status
from ..wire.topics import DIAGNOSTICS
from .qos import profile


class EndWithPlant:
    def __init__(self, node):
        self.node = node
        self.ended: str | None = None  # why the node ends ("the run ended (complete)"), or None
        if node.param("end_with_run"):
            node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on, profile(qos.STATUS))

    def _on(self, msg) -> None:
        if self.ended is not None:
            return
        for r in status.reports_of(msg):
            run = r.values.get("run")
            if (r.kind == status.RUN and r.node == PENDULUM_PLANT and r.values.get("state") in status.FINAL
                    and (not run or not self.node.run_id or run == self.node.run_id)):
                self.ended = f"the run ended ({r.values['state']})"
                self.node.get_logger().info(f"{self.ended}: stopping (end_with_run)")


class PdGains:
    """The feedforward's Kp, Kd follow pd_controller's (#20, core/sync/gains.py): its configuration reports announce
    the gains and the sample they apply from; `due(k)` gives the change in force at sample k. An announcement for a
    sample the feedforward has already computed stops it with one line."""

    def __init__(self, node):
        self.node = node
        self.schedule = gains.Schedule()
        self.started = False  # pd_controller's gains from sample 0 are known
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on, profile(qos.STATUS))

    def _on(self, msg) -> None:
        for r in status.reports_of(msg):
            run = r.values.get("run")
            if r.kind != status.CONFIGURATION or r.node != PD_CONTROLLER or "kp" not in r.values \
                    or (run and self.node.run_id and run != self.node.run_id):
                continue
            change = gains.Change(int(r.values["sample"]), tuple(r.values["kp"]), tuple(r.values["kd"]))
            done = self.node.last_computed
            if change.k_from <= done and change.k_from > 0:
                self.node.fail(f"pd_controller's kp, kd from sample {change.k_from} reached the feedforward after "
                               f"sample {done}: the two controllers would disagree; stopping")
                return
            self.schedule.add(change)
            self.started = self.started or change.k_from == 0
