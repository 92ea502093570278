"""The plant's timing statistics, the ROS way (published on diagnostics about once a second, summarised at the end):

  jitter    release jitter of a tick: actual minus planned wall time (what cyclictest reports); realtime only
  latency   loop latency: joint_states k published -> each contribution k arrived (wall time)
  late      contributions that arrived after the tick they were meant for (sample k's is meant for tick k + 1)
  missed    ticks that found their contribution absent and applied an older one (zero-order hold)
  age       how many samples old the applied contribution was (0: computed from the state just before the tick)
"""

from __future__ import annotations

import time
from array import array

import numpy as np

#: The shortest control period the realtime plant is allowed to tick at (a Python process, 10 kHz).
REALTIME_MIN_DT = 1e-4


def _percentiles(values: array, qs=(50, 99)) -> dict:
    if not len(values):
        return {f"p{q}": None for q in qs} | {"max": None}
    a = np.frombuffer(values, dtype=np.float64)
    out = {f"p{q}": float(np.percentile(a, q)) for q in qs}
    out["max"] = float(a.max())
    return out


class Timing:
    def __init__(self, sync: str, topics: tuple[str, ...]):
        self.sync = sync
        self.topics = topics
        self.ticks = 0
        self.late = [0] * len(topics)
        self.missed = [0] * len(topics)
        self.latency = array("d")
        self.jitter = array("d")
        self.age_max = 0
        self.first_missed: dict[str, int] = {}  # topic -> the first tick that missed its contribution
        self.published: dict[int, float] = {}  # sample -> wall time its joint_states went out

    def sent(self, k: int) -> None:
        self.published[k] = time.perf_counter()

    def arrived(self, i: int, k: int, late: bool) -> None:
        t = self.published.get(k)
        if t is not None:
            self.latency.append(time.perf_counter() - t)
        if late:
            self.late[i] += 1

    def step(self) -> None:
        """A lockstep sample completed."""
        self.ticks += 1

    def tick(self, planned: float, actual: float, ages: list[int]) -> None:
        """A realtime tick: its release jitter and the age of each contribution it applied."""
        self.ticks += 1
        self.jitter.append(actual - planned)
        for i, age in enumerate(ages):
            if age > 0:
                self.missed[i] += 1
                self.first_missed.setdefault(self.topics[i], self.ticks)
            self.age_max = max(self.age_max, age)

    def forget_before(self, k: int) -> None:
        """Drop publish times no contribution will refer to any more (bounded memory)."""
        for j in [j for j in self.published if j < k]:
            del self.published[j]

    def summary(self) -> dict:
        """metrics.json's "timing": {"sync", "ticks", "late", "missed", "latency_s", "jitter_s", "age_max"}."""
        out = {"sync": self.sync, "ticks": self.ticks,
               "late": dict(zip(self.topics, self.late)), "missed": dict(zip(self.topics, self.missed)),
               "latency_s": _percentiles(self.latency)}
        if self.sync == "realtime":
            j = _percentiles(self.jitter, (99,))
            out["jitter_s"] = j
            out["age_max"] = self.age_max
            out["first_missed_tick"] = dict(self.first_missed)
        return out
