"""The graph's QoS, stated once: what its publishers offer and its members' subscribers ask for (#19).

Writers never wait for a reader: the data topics are RELIABLE with KEEP_LAST history (DATA). A reader that falls
more than `depth` samples behind, stops spinning or is frozen simply misses samples; the writer overwrites them
and goes on. The graph's own members (the controllers, the plant, the recorder) read KEEP_ALL (MEMBER) and never
fall that far behind: the controllers and the plant run in lockstep, and the plant holds the next sample while
the recorder is more than core/sync/loop.py's window behind (it reports its progress on recorder/progress).
An observer (`ros2 topic echo`, a logger, a slow second host) gets every sample it keeps up with, in order, and
loses the oldest ones when it does not: "the newest samples, reliably delivered while it keeps up".

Plain data here (no ROS import); nodes/qos.py makes the rclpy QoSProfile, bag/writer.py the rosbag2 metadata entry.
"""

from __future__ import annotations

from . import topics as T

#: Data topics as the graph's writers offer them: RELIABLE, KEEP_LAST `depth` (never blocks on a reader).
DATA = {"reliability": "reliable", "history": "keep_last", "depth": 1000, "durability": "volatile"}
#: Data topics as the graph's members read them: KEEP_ALL, so that no history of the reader's own drops a sample.
MEMBER = {"reliability": "reliable", "history": "keep_all", "depth": 1000, "durability": "volatile"}
#: How far (samples) the plant may run ahead of a member's reported progress: well inside DATA's depth.
MEMBER_WINDOW = DATA["depth"] // 2
#: Status (diagnostics): latched for late joiners (the bring-up, the recorder), a long history.
STATUS = {"reliability": "reliable", "history": "keep_last", "depth": 1000, "durability": "transient_local"}
#: /parameter_events as rclpy publishes it.
PARAMETER_EVENTS = {"reliability": "reliable", "history": "keep_last", "depth": 1000, "durability": "volatile"}

#: The live view's taps (nodes/live_view.py): BEST_EFFORT, so a reader that does not keep up never holds a writer
#: back (a RELIABLE one would: the graph's writers are KEEP_ALL), and KEEP_LAST 1, the newest sample, taken at
#: the view's own rate. Event topics (diagnostics, parameter events, logs) keep a few more, each one matters.
TAP = {"reliability": "best_effort", "history": "keep_last", "depth": 1, "durability": "volatile"}
TAP_EVENTS = {"reliability": "best_effort", "history": "keep_last", "depth": 100, "durability": "volatile"}
#: Diagnostics whose writers latch them (STATUS): RELIABLE and TRANSIENT_LOCAL, so a viewer that comes late gets the
#: reports already published (a best-effort reader gets no history); KEEP_LAST 10, so it never holds a writer back
#: and a new viewer gets at most ten at once (Lichtblick alerts over 60 messages per second of its time).
TAP_STATUS = {"reliability": "reliable", "history": "keep_last", "depth": 10, "durability": "transient_local"}


def desired(lookahead_blocks: int = 50) -> dict:
    """Desired blocks as the generator offers them: TRANSIENT_LOCAL so late joiners get the blocks already published
    (the history holds four times the lookahead)."""
    return {"reliability": "reliable", "history": "keep_last", "depth": 4 * lookahead_blocks + 4,
            "durability": "transient_local"}


#: Desired blocks as a reader asks for them: KEEP_ALL, so that no history depth of the reader's own drops part of
#: what the writer replays to a late joiner (the writer's lookahead is not the reader's to know).
DESIRED_READER = {"reliability": "reliable", "history": "keep_all", "depth": 1000, "durability": "transient_local"}


def offered(topic: str, lookahead_blocks: int = 50) -> dict:
    """What the graph's publisher of `topic` (a contract name, or /parameter_events) offers."""
    name = topic.rstrip("/").split("/")[-1] if topic != T.PARAMETER_EVENTS else topic
    if topic.endswith(T.DESIRED):
        return desired(lookahead_blocks)
    if name == T.DIAGNOSTICS:
        return STATUS
    if topic == T.PARAMETER_EVENTS:
        return PARAMETER_EVENTS
    return DATA
