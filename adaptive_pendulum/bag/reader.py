"""Open a bag (a rosbag2 directory or a lone .mcap), check it, and hand out one topic's messages as arrays.

metadata.yaml is read when present (and cross-checked against the .mcap); without it the .mcap alone is
used. Errors name the problem in one line (BagError, the CLI exits 2).
"""

from __future__ import annotations

import json

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..wire import cdr
from ..wire.topics import PARAMETER_EVENT_TYPE
from . import BagError
from .mcap_io import scan
from .params import apply_event, python_value
from ..wire import status


@dataclass
class Topic:
    name: str
    type: str
    count: int
    log_ns: np.ndarray  # log times (simulated ns), file order
    sizes: np.ndarray
    blob: bytes
    seq: np.ndarray  # ordinal of each message in the file (file order across topics)

    def messages(self):
        """(log time, raw CDR bytes) per message, file order."""
        ends = np.cumsum(self.sizes)
        mv = memoryview(self.blob)
        for t, a, b in zip(self.log_ns.tolist(), (ends - self.sizes).tolist(), ends.tolist()):
            yield t, mv[a:b]




def _matcher(names: list[str]):
    exact = {n for n in names if n.startswith("/")}
    tails = tuple("/" + n for n in names if not n.startswith("/"))
    return lambda topic: topic in exact or topic.endswith(tails)


def recorded_remaps(metadata: dict | None) -> dict[str, str]:
    """The remaps of the recorded run, as the recorder stored them (custom_data "topics": JSON {contract: name})."""
    raw = ((metadata or {}).get("custom_data") or {}).get("topics")
    try:
        got = json.loads(raw) if isinstance(raw, str) else (raw or {})
    except ValueError:
        return {}
    return {str(k): str(v) for k, v in got.items()} if isinstance(got, dict) else {}


def mcap_path(path: str | Path) -> tuple[Path, dict | None]:
    """The .mcap of a bag and its metadata.yaml content (None when absent)."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p} does not exist")
    if p.is_file():
        if p.suffix != ".mcap":
            raise BagError(f"{p} is not a bag (expected a bag directory or a .mcap file)")
        return p, None
    meta = None
    mfile = p / "metadata.yaml"
    if mfile.is_file():
        try:
            doc = yaml.safe_load(mfile.read_text())
            meta = doc["rosbag2_bagfile_information"]
            files = list(meta.get("relative_file_paths") or [])
        except (yaml.YAMLError, KeyError, TypeError, AttributeError):
            raise BagError(f"{mfile} is not rosbag2 metadata (no rosbag2_bagfile_information)") from None
        if meta.get("storage_identifier") not in (None, "mcap"):
            raise BagError(f"{p} is a {meta.get('storage_identifier')} bag; only mcap storage is read")
        if len(files) > 1:
            raise BagError(f"{p} is split into {len(files)} files; only single-file bags are read")
        if files:
            f = p / files[0]
            if not f.is_file():
                raise BagError(f"{p}: metadata.yaml names {files[0]}, which is missing")
            return f, meta
    found = sorted(p.glob("*.mcap"))
    if not found:
        raise BagError(f"{p} is not a bag (no metadata.yaml and no .mcap in it)")
    if len(found) > 1:
        raise BagError(f"{p} holds {len(found)} .mcap files; name one of them")
    return found[0], meta


class Bag:
    """A bag's topics and messages (only the topics asked for are kept in memory)."""

    def __init__(self, path: str | Path, topics: list[str] | None = None, *, salvage: bool = False,
                 progress=None, remap: dict[str, str] | None = None):
        """topics: names to keep the messages of, each in any namespace ('joint_states' keeps /ns/joint_states);
        None keeps all. /parameter_events is always kept. progress(done, total): bytes read so far.
        remap: contract name -> the name it was recorded under (`joint_states` -> `/measured`), on top of what the
        recorder stored (custom_data "topics", the remaps of the run it recorded)."""
        self.path = Path(path)
        self.file, self.metadata_yaml = mcap_path(path)
        self.remap = {**recorded_remaps(self.metadata_yaml), **(remap or {})}
        if topics is not None:
            topics = [self.remap.get(t, t) for t in topics]
        wanted = None if topics is None else _matcher(list(topics) + ["/parameter_events"])
        self.contents, msgs = scan(str(self.file), wanted, salvage=salvage, progress=progress)
        c = self.contents
        if c.profile != "ros2":
            raise BagError(f"{self.file.name} is an MCAP file but not a ROS 2 bag (profile {c.profile!r})")
        self.types = {}
        self.topics: dict[str, Topic] = {}
        empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), b"", np.zeros(0, np.int64))
        for cid, ch in c.channels.items():
            schema = c.schemas.get(ch.schema_id)
            typ = schema.name if schema else ""
            self.types[ch.topic] = typ
            if wanted is None or wanted(ch.topic):
                t, n, blob, seq = msgs.get(cid, empty)
                prev = self.topics.get(ch.topic)
                if prev is not None:  # one topic on two channels: concatenate
                    t, n, blob, seq = (np.concatenate([prev.log_ns, t]), np.concatenate([prev.sizes, n]),
                                       prev.blob + blob, np.concatenate([prev.seq, seq]))
                self.topics[ch.topic] = Topic(ch.topic, typ, int(t.size), t, n, blob, seq)
        self.info = c.metadata.get("adaptive_pendulum", {})
        rosbag2 = c.metadata.get("rosbag2", {}).get("serialized_metadata")
        self.metadata = self.metadata_yaml
        if self.metadata is None and rosbag2:
            try:
                self.metadata = yaml.safe_load(rosbag2)
            except yaml.YAMLError:
                self.metadata = None
        if self.metadata_yaml is not None and c.complete:
            self._cross_check()

    def _cross_check(self) -> None:
        want = {e["topic_metadata"]["name"]: e["message_count"]
                for e in self.metadata_yaml.get("topics_with_message_count") or []}
        for name, count in want.items():
            if name in self.topics and self.topics[name].count != count:
                raise BagError(f"{self.path}: metadata.yaml says {count} messages on {name}, the .mcap holds "
                               f"{self.topics[name].count}")

    @property
    def scenario(self) -> str | None:
        custom = (self.metadata or {}).get("custom_data") or {}
        return self.info.get("scenario") or custom.get("scenario") or None

    def topic(self, name: str, type_name: str | None = None) -> Topic:
        t = self.topics.get(name)
        if t is None or t.count == 0:
            have = ", ".join(sorted(n for n, x in self.topics.items() if x.count)) or "none"
            raise BagError(f"{self.path}: no messages on {name} (topics with messages: {have})")
        if type_name and t.type != type_name:
            raise BagError(f"{self.path}: {name} has type {t.type}, expected {type_name}")
        return t

    def offered_qos(self, name: str) -> list[dict]:
        """The recorded publishers' QoS of a topic (channel metadata offered_qos_profiles), [] if unknown."""
        for ch in self.contents.channels.values():
            if ch.topic == name:
                try:
                    q = yaml.safe_load(ch.metadata.get("offered_qos_profiles") or "[]")
                except yaml.YAMLError:
                    return []
                return [e for e in q if isinstance(e, dict)] if isinstance(q, list) else []
        return []

    def find(self, suffix: str) -> str | None:
        """The recorded topic of contract name `suffix`: its remap (`self.remap`), else the topic named `suffix` in
        any namespace ('/x' + suffix), shortest first."""
        if suffix in self.remap:
            name = self.remap[suffix]
            name = name if name.startswith("/") else "/" + name
            return name if name in self.types else None
        names = sorted((n for n in self.types if n == "/" + suffix or n.endswith("/" + suffix)), key=len)
        return names[0] if names else None

    def parameters(self, until_ns: int | None = None) -> dict[str, dict]:
        """{node: {parameter: value}} from /parameter_events up to `until_ns` (all if None), in log-time order."""
        state: dict[str, dict] = {}
        for log, event in self._events():
            if until_ns is not None and log > until_ns:
                break
            apply_event(state, event)
        return state

    def initial_parameters(self) -> dict[str, dict]:
        """{node: {parameter: value}} as each node started: its announcement (new_parameters) alone."""
        state: dict[str, dict] = {}
        for _, event in self._events():
            if event.new_parameters:
                apply_event(state, {"node": event.node, "new_parameters": event.new_parameters,
                                    "changed_parameters": [], "deleted_parameters": []})
        return state

    def reports(self) -> list:
        """Every report on a diagnostics topic (wire/status.py), in log-time order."""

        out = []
        for name, t in self.topics.items():
            if name.rstrip("/").split("/")[-1] != "diagnostics":
                continue
            for log, data in sorted(t.messages(), key=lambda m: m[0]):
                try:
                    out += status.decode(data)
                except Exception as exc:  # noqa: BLE001 - a corrupt report names itself
                    raise BagError(f"{self.path}: unreadable DiagnosticArray on {name} "
                                   f"at log time {log} ns ({exc})") from None
        return sorted(out, key=lambda r: r.stamp_ns)

    def parameter_changes(self) -> list[tuple[int, str, dict]]:
        """(log time, node, {name: value}) of every set during the run (changed_parameters of the events)."""
        out = []
        for log, event in self._events():
            changed = {p.name: python_value(p.value) for p in event.changed_parameters}
            if changed:
                out.append((log, event.node, changed))
        return out

    def _events(self):
        t = self.topics.get("/parameter_events")
        if t is None:
            return
        msgs = list(t.messages())
        for i in np.argsort(t.log_ns, kind="stable").tolist():
            log, data = msgs[i]
            try:
                event = cdr.decode(PARAMETER_EVENT_TYPE, data)
            except Exception as exc:  # noqa: BLE001 - a corrupt event names itself
                raise BagError(f"{self.path}: unreadable ParameterEvent at log time {log} ns ({exc})") from None
            yield log, event
