"""The rclpy QoSProfile of one of wire/qos.py's plain QoS dicts."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def profile(q: dict) -> QoSProfile:
    return QoSProfile(reliability=ReliabilityPolicy[q["reliability"].upper()],
                      history=HistoryPolicy[q["history"].upper()], depth=int(q["depth"]),
                      durability=DurabilityPolicy[q["durability"].upper()])
