"""A fast chunked MCAP writer and a linear MCAP reader (the per-message hot paths of the `mcap` package are ~15 us).

The records other than Message and Message Index are mcap's own (`mcap.records`); messages are packed with
struct (one at a time, the recorder) or numpy (many same-size messages at once, offline runs). Every chunk
is written to the file as soon as it is complete, so a killed writer leaves every finished chunk readable.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from array import array
from dataclasses import dataclass, field

import numpy as np
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)

from ..core import memory
from . import BagError

MAGIC = b"\x89MCAP0\r\n"
_MSG = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_REC = struct.Struct("<BQ")
_MSG_FIELDS = struct.Struct("<HIQQ")
LIBRARY = "adaptive_pendulum mcap_io"


def _message_dtype(size: int) -> np.dtype:
    return np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("log", "<u8"), ("pub", "<u8"),
                     ("data", "u1", (size,))])


class McapWriter:
    """Chunked, uncompressed, fully indexed MCAP (what rosbag2's default mcap storage writes)."""

    def __init__(self, path: str | os.PathLike, *, profile: str = "ros2", library: str = LIBRARY,
                 chunk_size: int = 1 << 20):
        self._f = open(path, "wb", buffering=0)
        self._pos = 0
        self._good = 0  # the end of the last record written whole (abandon() cuts the file back to it)
        self.chunk_size = chunk_size
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self._flushed: dict[int, int] = {}  # channel id -> messages in written chunks
        self._span: tuple[int, int] | None = None  # (first, last) log time in written chunks
        self._chunk = bytearray()  # the open chunk; cleared in place, so appenders keep their reference
        self._index: dict[int, tuple[array, array]] = {}  # channel id -> (log times, offsets) in the open chunk
        self._put: dict[int, object] = {}
        self._last: dict[int, int] = {}  # channel id -> log time of its last message in written chunks
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._closed = False
        self.abandoned = False
        self._out(MAGIC)
        self._record(Header(profile=profile, library=library))

    # -- low level
    def _out(self, data) -> None:
        view = memoryview(data)
        while view.nbytes:
            n = self._f.write(view)
            view = view[n:]
            self._pos += n
        self._good = self._pos

    def _record(self, rec) -> int:
        b = RecordBuilder()
        rec.write(b)
        data = b.end()
        start = self._pos
        self._out(data)
        return start, len(data)

    # -- definitions
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._record(self.schemas[sid])
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        cid = len(self.channels) + 1
        self.channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                                     metadata=dict(metadata))
        self._flushed[cid] = 0
        self._index[cid] = (array("Q"), array("Q"))
        self._put[cid] = self.appender(cid)
        self._record(self.channels[cid])
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        start, length = self._record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=start, length=length, name=name))

    # -- messages
    def appender(self, cid: int):
        """put(log_time, data, publish_time=0): one message into the open chunk, written to the file once the
        chunk holds chunk_size bytes. The recorder's hot path: everything it needs is bound here."""
        times, offsets = self._index[cid]
        chunk, pack, limit, flush = self._chunk, _MSG.pack, self.chunk_size, self.flush

        def put(log_time: int, data, publish_time: int = 0) -> None:
            times.append(log_time)
            offsets.append(len(chunk))
            chunk.extend(pack(0x05, 22 + len(data), cid, 0, log_time, publish_time))
            chunk.extend(data)
            if len(chunk) >= limit:
                flush()

        return put

    def add(self, cid: int, log_time: int, data, publish_time: int = 0) -> None:
        self._put[cid](log_time, data, publish_time)

    @property
    def counts(self) -> dict[int, int]:
        """Messages per channel id, written or in the open chunk."""
        return {cid: n + len(self._index[cid][0]) for cid, n in self._flushed.items()}

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def _open_span(self) -> tuple[int, int] | None:
        times = [np.frombuffer(t, dtype=np.uint64) for t, _ in self._index.values() if len(t)]
        if not times:
            return None
        return int(min(t.min() for t in times)), int(max(t.max() for t in times))

    def _whole_span(self) -> tuple[int, int] | None:
        spans = [s for s in (self._span, self._open_span()) if s is not None]
        return (min(s[0] for s in spans), max(s[1] for s in spans)) if spans else None

    @property
    def start_time(self) -> int | None:
        span = self._whole_span()
        return span[0] if span else None

    @property
    def end_time(self) -> int:
        span = self._whole_span()
        return span[1] if span else 0

    def last_time(self, cid: int) -> int | None:
        """Log time of the last message added on a channel (None before its first)."""
        times = self._index[cid][0]
        return times[-1] if len(times) else self._last.get(cid)

    @property
    def chunk_count(self) -> int:
        """Chunks written to the file so far."""
        return len(self._chunk_indexes)

    def add_many(self, cid: int, log_times: np.ndarray, payloads: np.ndarray, publish_times: np.ndarray | None = None):
        """Many same-size messages on one channel: payloads is (n, size) uint8."""
        n, size = payloads.shape
        dt = _message_dtype(size)
        log_times = np.asarray(log_times, dtype=np.uint64)
        pub = log_times if publish_times is None else np.asarray(publish_times, dtype=np.uint64)
        a = 0
        while a < n:
            b = min(n, a + max(1, (self.chunk_size - len(self._chunk)) // dt.itemsize))
            rec = np.empty(b - a, dtype=dt)
            rec["op"], rec["len"], rec["cid"], rec["seq"] = 0x05, 22 + size, cid, 0
            rec["log"], rec["pub"], rec["data"] = log_times[a:b], pub[a:b], payloads[a:b]
            idx = self._index[cid]
            idx[0].frombytes(log_times[a:b].tobytes())
            idx[1].frombytes((len(self._chunk) + np.arange(b - a, dtype=np.uint64) * dt.itemsize).tobytes())
            self._chunk.extend(rec.tobytes())
            if len(self._chunk) >= self.chunk_size:
                self.flush()
            a = b

    @property
    def pending(self) -> int:
        """Bytes in the open chunk (not yet in the file)."""
        return len(self._chunk)

    def flush(self) -> None:
        """Write the open chunk and its message indexes (nothing if it is empty)."""
        if not self._chunk:
            return
        data = bytes(self._chunk)
        lo, hi = self._open_span()
        self._span = (lo, hi) if self._span is None else (min(lo, self._span[0]), max(hi, self._span[1]))
        chunk = Chunk(compression="", data=data, message_start_time=lo, message_end_time=hi,
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        start, length = self._record(chunk)
        index_start = self._pos
        offsets = {}
        parts = []
        pos = index_start
        for cid, (t, off) in self._index.items():
            if not len(t):
                continue
            t = np.frombuffer(t, dtype=np.uint64)
            order = np.argsort(t, kind="stable")
            pairs = np.empty((t.size, 2), dtype="<u8")
            pairs[:, 0], pairs[:, 1] = t[order], np.frombuffer(off, dtype=np.uint64)[order]
            body = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + 16 * t.size, cid, 16 * t.size) + pairs.tobytes()
            offsets[cid] = pos
            pos += len(body)
            parts.append(body)
        self._out(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=start, chunk_length=length, message_index_offsets=offsets,
            message_index_length=pos - index_start, compression="", compressed_size=len(data),
            uncompressed_size=len(data)))
        for cid, (t, off) in self._index.items():
            if len(t):
                self._flushed[cid] += len(t)
                self._last[cid] = t[-1]
                del t[:], off[:]
        del self._chunk[:]

    def finish(self) -> None:
        """Last chunk, data end, summary (schemas, channels, statistics, chunk and metadata indexes), footer."""
        if self._closed:
            return
        self.flush()
        self._record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        b = RecordBuilder()
        groups = []
        for opcode, records in ((Opcode.SCHEMA, self.schemas.values()), (Opcode.CHANNEL, self.channels.values()),
                                (Opcode.STATISTICS, [self.statistics()]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                                (Opcode.METADATA_INDEX, self._metadata_indexes)):
            g = b.count
            for r in records:
                r.write(b)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g, group_length=b.count - g))
        offset_start = summary_start + b.count
        for s in groups:
            s.write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), crc)
        self._out(summary)
        self._record(Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc))
        self._out(MAGIC)
        self._f.close()
        self._closed = True

    @property
    def finished(self) -> bool:
        """The file is whole (footer and magic written)."""
        return self._closed and not self.abandoned

    def abandon(self) -> tuple[int, int | None]:
        """After a write failed (a full disk): cut the file back to its last whole record and close it, without
        footer, so that a reader sees it as truncated (`--salvage` reads its complete chunks). Returns (chunks
        kept, log time of their last message or None)."""
        if not self._closed:
            self._closed = self.abandoned = True
            try:
                os.ftruncate(self._f.fileno(), self._good)
            except OSError:
                pass
            try:
                self._f.close()
            except OSError:
                pass
        ends = [c.message_end_time for c in self._chunk_indexes]
        return len(ends), max(ends) if ends else None

    def statistics(self) -> Statistics:
        return Statistics(message_count=self.message_count, schema_count=len(self.schemas),
                          channel_count=len(self.channels), attachment_count=0,
                          metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
                          message_start_time=self.start_time or 0, message_end_time=self.end_time,
                          channel_message_counts=dict(self.counts))


@dataclass
class McapContents:
    """What a linear read of an MCAP file found."""

    path: str
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False  # footer and magic found
    chunks_read: int = 0
    truncated_at: int | None = None  # file offset of the first incomplete record (salvaged reads)


def _parse(cls, data) -> object:
    return cls.read(ReadDataStream(io.BytesIO(data)))


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "":
        return chunk.data
    try:
        if chunk.compression == "zstd":
            import zstandard
            return zstandard.decompress(chunk.data, chunk.uncompressed_size)
        if chunk.compression == "lz4":
            import lz4.frame
            return lz4.frame.decompress(chunk.data)
    except ImportError:
        raise BagError(f"chunks compressed with {chunk.compression}: install the Python package for it") from None
    raise BagError(f"unknown chunk compression {chunk.compression!r}")


def scan(path: str, wanted=None, *, salvage: bool = False, progress=None):
    """Read an MCAP file front to back. Returns (contents, {channel id: (log times, sizes, concatenated data)}).

    Each value also carries the messages' ordinals in the file (4th element). Only messages of topics for which
    `wanted(topic)` is true (wanted None: all) are kept. A file without footer is an error unless `salvage` (then
    every complete chunk before the cut is read, as after a killed recorder).
    """
    size = os.path.getsize(path)
    memory.check(memory.READ_FACTOR * size, f"reading {path} ({memory.human(size)})", error=BagError)
    with open(path, "rb") as f:
        buf = f.read()
    name = os.path.basename(path)
    if len(buf) < 8 or buf[:8] != MAGIC:
        raise BagError(f"{path} is not an MCAP file (bad magic)")
    out = McapContents(path=path)
    complete = len(buf) >= 16 and buf[-8:] == MAGIC
    msgs: dict[int, tuple[array, array, list, array]] = {}
    keep: dict[int, bool] = {}
    ordinal = [0]

    def on_message(mv, p, end):
        cid, _, log, _ = _MSG_FIELDS.unpack_from(mv, p)
        k = keep.get(cid)
        if k is None:
            ch = out.channels.get(cid)
            k = keep[cid] = ch is not None and (wanted is None or bool(wanted(ch.topic)))
        ordinal[0] += 1
        if k:
            e = msgs.get(cid)
            if e is None:
                e = msgs[cid] = (array("Q"), array("Q"), [], array("Q"))
            e[0].append(log)
            e[1].append(end - p - 22)
            e[2].append(mv[p + 22:end])
            e[3].append(ordinal[0])

    def records(mv, start, stop, top: bool):
        p = start
        while p + 9 <= stop:
            op, length = _REC.unpack_from(mv, p)
            body, end = p + 9, p + 9 + length
            if end > stop:
                if top:
                    return p
                raise BagError(f"{name}: chunk record overruns its chunk (corrupt file)")
            if op == Opcode.MESSAGE:
                on_message(mv, body, end)
            elif op == Opcode.CHUNK:
                chunk = _parse(Chunk, mv[body:end])
                data = _decompress(chunk)
                if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
                    raise BagError(f"{name}: chunk at offset {p} fails its CRC (corrupt file)")
                records(memoryview(data), 0, len(data), False)
                out.chunks_read += 1
                if progress:
                    progress(end, size)
            elif op == Opcode.SCHEMA:
                s = _parse(Schema, mv[body:end])
                out.schemas[s.id] = s
            elif op == Opcode.CHANNEL:
                c = _parse(Channel, mv[body:end])
                out.channels[c.id] = c
            elif op == Opcode.METADATA:
                m = _parse(Metadata, mv[body:end])
                out.metadata[m.name] = m.metadata
            elif op == Opcode.HEADER:
                h = _parse(Header, mv[body:end])
                out.profile, out.library = h.profile, h.library
            elif op in (Opcode.DATA_END, Opcode.FOOTER) and top:
                return None
            p = end
        return p if p < stop else None

    mv = memoryview(buf)
    try:
        cut = records(mv, 8, len(buf) - (8 if complete else 0), True)
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, BagError):
            raise
        raise BagError(f"{name}: unreadable record ({exc}); the file is corrupt") from None
    out.complete = complete and cut is None
    if not out.complete:
        if not salvage:
            raise BagError(f"{name} is truncated (no MCAP footer{'' if cut is None else f', cut at byte {cut}'}): "
                           "the writer did not finish; `--salvage` reads its complete chunks")
        out.truncated_at = cut if cut is not None else len(buf)
    if progress:
        progress(size, size)
    result = {}
    for cid, (t, n, parts, seq) in msgs.items():
        result[cid] = tuple(np.frombuffer(a, dtype=np.uint64).astype(np.int64) for a in (t, n)) + (b"".join(parts),) + (
            np.frombuffer(seq, dtype=np.uint64).astype(np.int64),)
    return out, result
