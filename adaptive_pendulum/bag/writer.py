"""A rosbag2 (Jazzy) bag directory: `<dir>_0.mcap` plus `metadata.yaml` version 9, as `ros2 bag record` writes them.

MCAP side (rosbag2_storage_mcap): profile `ros2`; one schema per type (encoding `ros2msg`, definitions.py);
one channel per topic (message encoding `cdr`, metadata `offered_qos_profiles` = the publishers' QoS as a
YAML string and `topic_type_hash`); at the end a metadata record `rosbag2` whose `serialized_metadata` is the
bag metadata YAML. The same metadata, under `rosbag2_bagfile_information:`, is metadata.yaml.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from ..wire import qos as graph_qos
from ..wire.definitions import definition, type_hash
from . import BagError
from .mcap_io import McapWriter

INFINITE = {"sec": 9223372036, "nsec": 854775807}


def qos_entry(history="keep_last", depth=10, reliability="reliable", durability="volatile", deadline=None,
              lifespan=None, liveliness="automatic", liveliness_lease_duration=None,
              avoid_ros_namespace_conventions=False):
    """One offered QoS profile in metadata v9 form (policy names as rmw_qos_*_to_str spells them)."""
    return {"history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
            "deadline": dict(deadline or INFINITE), "lifespan": dict(lifespan or INFINITE), "liveliness": liveliness,
            "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE),
            "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions)}


def _dump(doc) -> str:
    class NoAliases(yaml.SafeDumper):
        def ignore_aliases(self, data):
            return True
    return yaml.dump(doc, Dumper=NoAliases, sort_keys=False, default_flow_style=False, width=1 << 16)


class BagWriter:
    """Writes one bag directory. Topics are added before their first message; close() finishes both files."""

    def __init__(self, directory: str | os.PathLike, *, chunk_size: int = 1 << 20, library: str = "adaptive_pendulum",
                 overwrite: bool = True, custom_data: dict[str, str] | None = None):
        self.dir = Path(directory)
        if self.dir.exists() and not self.dir.is_dir():
            raise BagError(f"bag output {self.dir} exists and is not a directory")
        self.dir.mkdir(parents=True, exist_ok=True)
        old = [p for p in self.dir.iterdir() if p.name == "metadata.yaml" or p.suffix == ".mcap"]
        if old and not overwrite:
            raise BagError(f"bag output {self.dir} already holds a bag ({old[0].name})")
        for p in old:
            p.unlink()
        self.file = f"{self.dir.resolve().name}_0.mcap"
        self.mcap = McapWriter(self.dir / self.file, profile="ros2", library=library, chunk_size=chunk_size)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, tuple[int, str, list[dict]]] = {}  # name -> (channel id, type, offered qos)
        self.custom_data = dict(custom_data or {})
        self.closed = False
        self._opened: tuple[float, int] | None = None  # (when, chunks written) the open chunk was first seen

    def flush_stale(self, now: float, period: float) -> None:
        """Write the open chunk once it has been open for `period` s of `now` (a monotonic clock), so a killed writer
        loses at most that much; call it now and then (the recorder: every 0.25 s)."""
        chunks = self.mcap.chunk_count
        if self.mcap.pending == 0:
            self._opened = None
        elif self._opened is None or self._opened[1] != chunks:
            self._opened = (now, chunks)  # a new chunk since the last look
        elif now - self._opened[0] > period:
            self.mcap.flush()
            self._opened = None

    def add_topic(self, name: str, type_name: str, offered_qos: list[dict] | None = None) -> int:
        if name in self.topics:
            return self.topics[name][0]
        if type_name not in self._schemas:
            self._schemas[type_name] = self.mcap.register_schema(type_name, "ros2msg", definition(type_name).encode())
        qos = [dict(q) for q in (offered_qos if offered_qos is not None else [qos_entry(**graph_qos.offered(name))])]
        cid = self.mcap.register_channel(name, "cdr", self._schemas[type_name], {
            "offered_qos_profiles": _dump(qos).rstrip("\n") if qos else "", "topic_type_hash": type_hash(type_name)})
        self.topics[name] = (cid, type_name, qos)
        return cid

    def write(self, cid: int, log_time_ns: int, data, publish_time_ns: int = 0) -> None:
        self.mcap.add(cid, log_time_ns, data, publish_time_ns)

    def write_many(self, cid: int, log_times_ns: np.ndarray, payloads: np.ndarray) -> None:
        self.mcap.add_many(cid, log_times_ns, payloads)

    def metadata(self) -> dict:
        m = self.mcap
        start = m.start_time or 0
        duration = m.end_time - start if m.message_count else 0
        topics = [{"topic_metadata": {"name": name, "type": t, "serialization_format": "cdr",
                                      "offered_qos_profiles": qos, "type_description_hash": type_hash(t)},
                   "message_count": m.counts[cid]} for name, (cid, t, qos) in self.topics.items()]
        return {"version": 9, "storage_identifier": "mcap", "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start}, "message_count": m.message_count,
                "topics_with_message_count": topics, "compression_format": "", "compression_mode": "",
                "relative_file_paths": [self.file],
                "files": [{"path": self.file, "starting_time": {"nanoseconds_since_epoch": start},
                           "duration": {"nanoseconds": duration}, "message_count": m.message_count}],
                "custom_data": dict(self.custom_data), "ros_distro": "jazzy"}

    def abandon(self) -> str:
        """After a failed write (a full disk): keep the .mcap's complete chunks, write no metadata.yaml (nothing
        half-written looks whole); returns what is kept, in words."""
        whole = self.mcap.finished
        chunks, end = self.mcap.abandon()
        self.closed = True
        path = self.dir / self.file
        if whole:
            return f"kept {path} whole (without metadata.yaml: the .mcap alone is read)"
        if not chunks:
            return f"{path} holds no complete chunk: nothing of the run is kept"
        return (f"kept {path}: its first {chunks} chunk{'s' if chunks > 1 else ''} (messages up to t = "
                f"{end * 1e-9:.3f} s), without footer or metadata.yaml: "
                f"`adaptive-pendulum analyze --salvage {self.dir}` reads them")

    def close(self) -> dict:
        """Finish the .mcap (rosbag2 metadata record, summary, footer) and write metadata.yaml; returns the metadata."""
        if self.closed:
            return self.metadata()
        meta = self.metadata()
        self.mcap.flush()
        self.mcap.add_metadata("rosbag2", {"serialized_metadata": _dump(meta)})
        self.mcap.finish()
        tmp = self.dir / "metadata.yaml.tmp"
        try:
            tmp.write_text(_dump({"rosbag2_bagfile_information": meta}))
            os.replace(tmp, self.dir / "metadata.yaml")
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
        self.closed = True
        return meta
