"""What the nodes report on `diagnostics` (diagnostic_msgs/DiagnosticArray), one vocabulary for the nodes, the
bring-up, the recorder and the analysis. The header stamp is the simulated time of the sample a report is about,
so a bag orders reports among the samples.

Reports (DiagnosticStatus name "<node>: <kind>"):
  run            pendulum_plant, about once a second and at the end: state (running, complete, stopped,
                 diverged, failed), the sample reached, rate, the reason of an early end, held torques, and the
                 last sample it published or received on each topic (what a recorder must hold at the end)
  ready          each controller, once before sample 0: its readers have matched the plant's writers (joint_states,
                 desired) and its writers every reader the graph shows; the plant starts only when all are ready
  configuration  feedforward_controller (each new segment: law, learning on/off, gains) and pd_controller (kp, kd)
  parameters     any node: a parameter set it refused, with the reason
  trajectory     trajectory_generator at start: its segments' types and starts, and a warning for each join
                 that is discontinuous in angle or velocity
  input          a controller that refused an input's messages (another writer than the expected node's)
  lifecycle      any node, at each lifecycle transition: the state it reached, or why the transition failed
  bag            mcap_recorder, when it has closed a bag: where, how many messages, what it lacks
  claim          the bring-up (`adaptive-pendulum run`), at once: this run's id, process and start, so that a second
                 run in the same namespace refuses to start (app/bringup.py)
Values are strings (DiagnosticStatus KeyValue); lists and dicts are JSON.
"""

from __future__ import annotations

import json
import uuid
from dataclasses import dataclass, field

from ..core.sync.loop import COMPLETE, DIVERGED, FAILED, FINAL, RUNNING, STOPPED, WAITING  # noqa: F401 (the run states)
from . import cdr
from .topics import DIAGNOSTIC_TYPE

OK, WARN, ERROR = 0, 1, 2
RUN, READY, CONFIGURATION, PARAMETERS, TIMING, TRAJECTORY, INPUT, CLAIM, LIFECYCLE, BAG = (
    "run", "ready", "configuration", "parameters", "timing", "trajectory", "input", "claim", "lifecycle", "bag")


def new_run_id() -> str:
    """An experiment's id (`run` in every report): never a number, so that reading the report back keeps a string."""
    return f"run-{uuid.uuid4().hex[:12]}"


@dataclass
class Report:
    """One DiagnosticStatus: who (node, kind), how bad (level), a line of text and typed values."""

    node: str
    kind: str
    level: int = OK
    message: str = ""
    values: dict = field(default_factory=dict)
    stamp_ns: int = 0

    @property
    def name(self) -> str:
        return f"{self.node}: {self.kind}"

    def key_values(self) -> list[dict]:
        return [{"key": k, "value": v if isinstance(v, str) else json.dumps(v)} for k, v in self.values.items()]


def trajectory_values(schedule) -> dict:
    """The values of trajectory_generator's trajectory report on a core Schedule (the offline bag writes the same)."""
    return {"sample": 0, "types": list(schedule.types), "starts": list(schedule.starts),
            "discontinuities": schedule.discontinuities()}


def timing_report(t: dict) -> tuple[str, dict]:
    """pendulum_plant's timing report on the loop's timing summary: its line and the summary as flat key-values,
    for the ROS tools that read diagnostics (rqt_robot_monitor)."""
    flat = {"sync": t["sync"], "ticks": t["ticks"]}
    for key in ("late", "missed"):
        flat.update({f"{key} {topic}": n for topic, n in t[key].items()})
    for key in ("latency_s", "jitter_s"):
        flat.update({f"{key[:-2]} {q} (s)": v for q, v in (t.get(key) or {}).items()})
    lat = t["latency_s"]["p99"]
    text = f"{t['sync']}: {t['ticks']} ticks" + (f", loop latency p99 {lat * 1e3:.3f} ms" if lat is not None else "")
    return text, flat


def _value(text: str):
    try:
        return json.loads(text)
    except (ValueError, TypeError):
        return text


def reports_of(msg, stamp_ns: int | None = None) -> list[Report]:
    """The reports in a decoded DiagnosticArray (rclpy message or mcap_ros2 record)."""
    if stamp_ns is None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    out = []
    for st in msg.status:
        node, _, kind = st.name.partition(": ")
        out.append(Report(node.rsplit("/", 1)[-1], kind, int(st.level if isinstance(st.level, int) else ord(st.level)),
                          st.message, {kv.key: _value(kv.value) for kv in st.values}, stamp_ns))
    return out


def message_dict(reports: list[Report], stamp_ns: int) -> dict:
    """A DiagnosticArray as nested dicts (cdr.encode)."""
    return {"header": {"stamp": {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000},
                       "frame_id": ""},
            "status": [{"level": r.level, "name": r.name, "message": r.message, "hardware_id": "",
                        "values": r.key_values()} for r in reports]}


def encode(reports: list[Report], stamp_ns: int) -> bytes:
    return cdr.encode(DIAGNOSTIC_TYPE, message_dict(reports, stamp_ns))


def decode(data) -> list[Report]:
    return reports_of(cdr.decode(DIAGNOSTIC_TYPE, data))
