"""Managed nodes (#25): every node of the graph is a ROS 2 lifecycle node (rclpy.lifecycle), with the standard
transitions and their standard meaning:

  configure   read and check the parameters, build what the node runs (kernels loaded), create its publishers and
              subscriptions (`setup`)                                               unconfigured -> inactive
  activate    take part in the experiment (`start`)                                 inactive -> active
  deactivate  pause it (`pause`: the plant holds the lockstep at the current sample, or stops ticking in realtime,
              and says so on diagnostics)                                           active -> inactive
  cleanup     destroy what configure made (`teardown`): read-only parameters can be set again
                                                                                    inactive -> unconfigured
  shutdown    end: the process exits cleanly                                        any -> finalized

A transition that fails says why in one line (the log, and a `lifecycle` report on diagnostics) and leaves the node
in the state it was in. `autostart` (default true, as Nav2's lifecycle manager's) steps a node to active by itself,
so that `ros2 run adaptive_pendulum <node>` works as a plain node does; `adaptive-pendulum run` and the launch file
start the nodes with autostart false and step them in order (the plant last).
"""

from __future__ import annotations

from rclpy.lifecycle import TransitionCallbackReturn

from ..core.errors import BadInput
from ..wire import status

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = "unconfigured", "inactive", "active", "finalized"


class Managed:
    """The lifecycle glue of a node class deriving from (Managed, ..., LifecycleNode): hooks `setup`, `teardown`,
    `start`, `pause`; what `setup` creates (publishers, subscriptions, timers, clients) is destroyed at cleanup."""

    lc = UNCONFIGURED  # the lifecycle state this node is in
    transition_error: str | None = None  # why the last transition failed
    _autostarting = False
    _made: list | None = None  # entities created while configuring
    _owned: list = []

    # --- hooks -------------------------------------------------------------------------------------------------
    def setup(self) -> None:
        """configure: raise BadInput (one line) to refuse."""

    def teardown(self) -> None:
        """cleanup: release what setup made beyond its ROS entities (those go by themselves)."""

    def start(self) -> None:
        """activate."""

    def pause(self) -> None:
        """deactivate."""

    # --- what setup creates --------------------------------------------------------------------------------------
    def _track(self, entity):
        if self._made is not None:
            self._made.append(entity)
        return entity

    def create_publisher(self, *args, **kwargs):
        return self._track(super().create_publisher(*args, **kwargs))

    def create_subscription(self, *args, **kwargs):
        return self._track(super().create_subscription(*args, **kwargs))

    def create_timer(self, *args, **kwargs):
        return self._track(super().create_timer(*args, **kwargs))

    def create_client(self, *args, **kwargs):
        return self._track(super().create_client(*args, **kwargs))

    def _destroy_owned(self) -> None:
        for e in reversed(self._owned):
            kind = type(e).__name__
            destroy = {"Publisher": self.destroy_publisher, "Subscription": self.destroy_subscription,
                       "Timer": self.destroy_timer, "Client": self.destroy_client}.get(kind)
            if destroy is not None:
                destroy(e)
        self._owned = []

    # --- the transitions ---------------------------------------------------------------------------------------
    def _step(self, name: str, fn, to: str) -> TransitionCallbackReturn:
        try:
            fn()
        except BadInput as exc:
            return self._failed(name, str(exc))
        except Exception as exc:  # noqa: BLE001 - a bug, but the node must stay in a defined state and say why
            return self._failed(name, f"{type(exc).__name__}: {exc}")
        previous, self.lc, self.transition_error = self.lc, to, None
        self.get_logger().debug(f"{name}: {previous} -> {to}")
        self.report(status.LIFECYCLE, status.OK, f"{name}: {previous} -> {to}", {"state": to, "transition": name})
        return SUCCESS

    def _failed(self, name: str, why: str) -> TransitionCallbackReturn:
        self.transition_error = why
        if not self._autostarting:  # autostart: the process says it, in its one line (nodes/process.py)
            self.get_logger().error(f"{name} failed, still {self.lc}: {why}")
        self.report(status.LIFECYCLE, status.ERROR, f"{name} failed: {why}",
                    {"state": self.lc, "transition": name, "reason": why})
        return FAILURE

    def _configure(self) -> None:
        self._made = []
        try:
            self.setup()
        except BaseException:
            self._owned, self._made = self._made, None
            self._destroy_owned()
            raise
        self._owned, self._made = self._made, None

    def _cleanup(self) -> None:
        try:
            self.teardown()
        finally:
            self._destroy_owned()

    def on_configure(self, state) -> TransitionCallbackReturn:
        return self._step("configure", self._configure, INACTIVE)

    def on_activate(self, state) -> TransitionCallbackReturn:
        return self._step("activate", self.start, ACTIVE)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        return self._step("deactivate", self.pause, INACTIVE)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        return self._step("cleanup", self._cleanup, UNCONFIGURED)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        def down():
            if self.lc == ACTIVE:
                self.pause()
            if self.lc in (ACTIVE, INACTIVE):
                self._cleanup()
        return self._step("shutdown", down, FINALIZED)

    def on_error(self, state) -> TransitionCallbackReturn:
        self._owned = self._owned or []
        self._destroy_owned()
        self.lc = UNCONFIGURED
        return SUCCESS

    def autostart(self) -> str | None:
        """Step to active by itself (`autostart`): None, or why it could not (one line)."""
        self._autostarting = True
        try:
            for trigger in (self.trigger_configure, self.trigger_activate):
                if trigger() != SUCCESS:
                    return self.transition_error or f"{trigger.__name__} failed"
        finally:
            self._autostarting = False
        return None
