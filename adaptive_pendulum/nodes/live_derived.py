"""The live view's derived channels (#17): the estimates against their true values and the tracking error, computed
from the plant's parameters (core/analysis/live_series.py Monitor) as the source messages are forwarded."""

from __future__ import annotations

from ..core.analysis.live_series import Monitor
from ..core.errors import BadInput
from ..core.params import build as config
from ..wire import topics as T
from ..wire.live import PARAMETERS_SCHEMA, PARAMETERS_TOPIC, TRACKING_SCHEMA, TRACKING_TOPIC, present


class Derived:
    """One channel per derived topic (`<live_view>/parameters`, `<live_view>/tracking`), its clients, and the
    Monitor of the run (rebuilt when the plant's parameters change)."""

    def __init__(self, fqn: str, channel_of, values_of):
        """channel_of(topic, schema) makes a Foxglove channel; values_of() the plant's parameters (or {})."""
        self.parameters, self.tracking = f"{fqn}/{PARAMETERS_TOPIC}", f"{fqn}/{TRACKING_TOPIC}"
        self.channels = {self.parameters: channel_of(self.parameters, PARAMETERS_SCHEMA),
                         self.tracking: channel_of(self.tracking, TRACKING_SCHEMA)}
        self.clients: dict[str, set] = {t: set() for t in self.channels}
        self.source = {self.parameters: (T.ESTIMATES, T.MULTI_ARRAY_TYPE),
                       self.tracking: (T.JOINT_STATES, T.JOINT_STATE_TYPE)}  # what each is computed from
        self.values_of = values_of
        self.monitor: Monitor | None = None
        self.count = 0

    def __contains__(self, topic: str) -> bool:
        return topic in self.channels

    def watched(self) -> bool:
        return any(self.clients.values())

    def reset(self) -> None:
        """The plant's parameters changed: the monitor is rebuilt from the new values at the next sample."""
        self.monitor = None

    def _monitor(self) -> Monitor | None:
        if self.monitor is None:
            values = self.values_of()
            try:
                self.monitor = Monitor(config.pendulum_from(values), config.schedule_from(values), values["dt"])
            except (KeyError, TypeError, BadInput):
                return None
        return self.monitor

    def log(self, multi_array: bool, row, t_ns: int) -> None:
        """One source message (read by its stream: estimates `(k, values)`, or joint states `(k, x)`) forwarded."""
        monitor = self._monitor()
        if monitor is None:
            return
        if multi_array:
            topic, doc = self.parameters, monitor.parameters(*row)
        else:
            topic, doc = self.tracking, monitor.tracking(t_ns * 1e-9, row[1])
        if doc is not None and self.clients[topic]:
            self.channels[topic].log(present(doc), log_time=t_ns)
            self.count += 1
