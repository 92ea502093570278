"""One owner per gain (#20): pd_controller owns Kp, Kd of (8). The feedforward uses the same gains (Craig's servo
term (2) and adaptation signal (41), the delta rule's training signal (34)), so a change must apply to both from
the same sample: pd_controller applies a set `lead(dt)` samples after it lands and announces that sample at once
(its configuration report); the feedforward applies the announced gains from the same sample. An announcement that
reaches the feedforward after that sample is an error, never a silent disagreement."""

from __future__ import annotations

import math
from dataclasses import dataclass

LEAD_S = 0.1  # simulated seconds between a set and its first sample
LEAD_MIN = 200  # samples, at least


def lead(dt: float) -> int:
    return max(LEAD_MIN, int(math.ceil(LEAD_S / dt)))


@dataclass(frozen=True)
class Change:
    k_from: int
    kp: tuple[float, ...]
    kd: tuple[float, ...]


class Schedule:
    """The announced changes not yet in force, by their first sample."""

    def __init__(self):
        self.pending: list[Change] = []

    def add(self, change: Change) -> None:
        self.pending = sorted([c for c in self.pending if c.k_from != change.k_from] + [change],
                              key=lambda c: c.k_from)

    def due(self, k: int) -> Change | None:
        """The newest change in force at sample k (and drop it and the older ones), or None."""
        due = [c for c in self.pending if c.k_from <= k]
        if not due:
            return None
        self.pending = [c for c in self.pending if c.k_from > k]
        return due[-1]
