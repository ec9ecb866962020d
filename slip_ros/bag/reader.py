"""Read rosbag2 MCAP bags (a bag directory or one ``.mcap`` file) without rclpy.

Messages come out in log-time order as :class:`BagMessage` (topic, type, raw CDR
bytes, ``log_time_ns``, ``publish_time_ns``, sequence); :meth:`BagReader.decode`
turns one into a message object with mcap_ros2's dynamic decoder (schemas embedded
in the file, no ROS install needed).  For reading many messages of a few topics fast,
:meth:`BagReader.batches` gives them as :class:`MessageBatch` arrays (one per chunk and
group of chunks and topic, in write order): only the chunks holding a wanted topic are
decompressed, the
messages are found through the chunks' message indexes, and no per-message Python
object is made.  ``log_time_ns`` is whatever the recorder
stored; bags written by slip_ros carry simulation time there (see
:mod:`slip_ros.nodes.recorder`).

A file whose writer died (``kill -9``, power loss, full disk) has no summary and no
footer.  The reader then walks the records itself, keeps every complete chunk that
decompresses and passes its CRC, and stops at the first incomplete one:
:attr:`BagReader.truncated` is True and :attr:`BagReader.reason` says where the file
ends and what was recovered.  Pass ``recover=False`` to get a BagError instead.
"""
from __future__ import annotations

import heapq
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import breakup_chunk

from .metadata import METADATA_FILE, read_metadata
from .qos import QosProfile, qos_from_yaml
from .writer import TopicInfo

__all__ = ["BagReader", "BagMessage", "BagError", "MessageBatch", "read_at", "MCAP_MAGIC"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD = 1 + 8 + 8 + 8 + 4
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")        # channel id, sequence, log time, publish time
_MESSAGE_DATA = _RECORD_HEAD.size + _MESSAGE_HEAD.size   # record start -> message data
_INDEX_HEAD = struct.Struct("<HI")            # message index: channel id, entries' byte length


def read_at(buf: np.ndarray, pos: np.ndarray, dtype: str) -> np.ndarray:
    """Values of a little-endian numpy ``dtype`` (e.g. '<u4', '<f8') at byte positions
    ``pos`` of the uint8 array ``buf`` (unaligned reads; every pos + size <= len(buf))."""
    dt = np.dtype(dtype)
    pos = np.asarray(pos, dtype=np.int64)
    if pos.size == 0:
        return np.empty(0, dtype=dt)
    return buf[pos[:, None] + np.arange(dt.itemsize)].view(dt)[:, 0]


@dataclass(frozen=True)
class MessageBatch:
    """Messages of one topic from consecutive chunks of one file: message i's CDR bytes
    are ``buffer[start[i]:start[i] + size[i]]``.  ``chunk`` is the file offset of each
    message's chunk and ``record`` the offset of its record in the chunk (chunk -1:
    messages outside chunks, record = file offset); (``file``, ``chunk``, ``record``)
    orders messages as written."""

    topic: str
    type: str
    buffer: np.ndarray        # uint8, the decompressed chunk records (or loose messages)
    start: np.ndarray         # int64
    size: np.ndarray          # int64
    log_time_ns: np.ndarray   # int64
    file: int                 # index of the .mcap file in the bag
    chunk: np.ndarray         # int64, file offset of the chunk record
    record: np.ndarray        # int64

    def __len__(self) -> int:
        return int(self.start.size)

    def data(self, i: int) -> bytes:
        """The CDR bytes of message i."""
        a = int(self.start[i])
        return self.buffer[a:a + int(self.size[i])].tobytes()


class BagError(Exception):
    """A bag cannot be read: the message is one line naming the path and the reason."""


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: raw CDR ``data``; times in ns of the recording clock."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int


@dataclass
class _ChunkRef:
    offset: int          # file offset of the chunk record (opcode byte)
    start_ns: int
    end_ns: int


class _McapFile:
    """One MCAP file: complete (summary read by mcap) or truncated (records scanned)."""

    def __init__(self, path: Path, recover: bool):
        self.path = path
        size = path.stat().st_size
        if size == 0:
            raise BagError(f"{path}: empty file (0 bytes)")
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise BagError(f"{path}: not an MCAP file (starts with {head[:8]!r}, "
                               f"expected MCAP magic)")
            f.seek(max(0, size - len(MCAP_MAGIC) - _FOOTER_RECORD))
            tail = f.read()
        complete = (size >= 2 * len(MCAP_MAGIC) + _FOOTER_RECORD and tail.endswith(MCAP_MAGIC)
                    and tail[0] == Opcode.FOOTER)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.truncated = not complete
        self.reason: str | None = None
        self.header: Header | None = None
        self._chunks: list[_ChunkRef] = []
        self._loose: list[tuple[int, int, int, Message]] = []
        self._chunk_indexes: list = []
        self._complete = False
        if complete:
            self._read_summary()
        else:
            if not recover:
                raise BagError(f"{path}: truncated MCAP file (no footer: the writer did not "
                               f"finish it); open with recover=True to read what is complete")
            self._scan(size)

    # -- complete files -------------------------------------------------------------
    def _read_summary(self) -> None:
        with open(self.path, "rb") as f:
            try:
                reader = SeekingReader(f)
                self.header = reader.get_header()
                summary = reader.get_summary()
            except (McapError, struct.error, ValueError) as exc:
                raise BagError(f"{self.path}: corrupt MCAP file ({exc})") from None
        if summary is None or summary.statistics is None or (
                summary.statistics.message_count and not summary.chunk_indexes):
            # finished but written without a summary (or without chunk indexes): scan it
            # like a truncated file
            self.truncated = False
            self._scan(self.path.stat().st_size, complete=True)
            return
        self.schemas = dict(summary.schemas)
        self.channels = dict(summary.channels)
        stats = summary.statistics
        self.counts = {cid: stats.channel_message_counts.get(cid, 0) for cid in self.channels}
        if stats.message_count:
            self.start_ns, self.end_ns = stats.message_start_time, stats.message_end_time
        self._chunk_indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        self._complete = True

    # -- truncated files ------------------------------------------------------------
    def _scan(self, size: int, complete: bool = False) -> None:
        """Walk the records; keep complete chunks that decompress with a valid CRC."""
        self._complete = False
        pos = len(MCAP_MAGIC)
        stop_reason = None
        n_msgs = 0
        with open(self.path, "rb") as f:
            while True:
                if pos + _RECORD_HEAD.size > size:
                    if pos < size:
                        stop_reason = f"file ends inside a record header at byte {pos}"
                    else:
                        stop_reason = f"file ends after the last complete record at byte {pos}"
                    break
                f.seek(pos)
                opcode, length = _RECORD_HEAD.unpack(f.read(_RECORD_HEAD.size))
                body = pos + _RECORD_HEAD.size
                if body + length > size:
                    name = Opcode(opcode).name if opcode in Opcode._value2member_map_ else \
                        f"opcode {opcode:#x}"
                    stop_reason = (f"file ends inside a {name} record at byte {pos} "
                                   f"({body + length - size} bytes missing)")
                    break
                if opcode == Opcode.FOOTER:
                    break
                try:
                    if opcode == Opcode.HEADER:
                        self.header = Header.read(ReadDataStream(f))
                    elif opcode == Opcode.SCHEMA:
                        s = Schema.read(ReadDataStream(f))
                        self.schemas[s.id] = s
                    elif opcode == Opcode.CHANNEL:
                        c = Channel.read(ReadDataStream(f))
                        self.channels[c.id] = c
                    elif opcode == Opcode.MESSAGE:
                        m = Message.read(ReadDataStream(f), length)
                        self._count(m)
                        self._loose.append((m.log_time, pos, 0, m))
                        n_msgs += 1
                    elif opcode == Opcode.CHUNK:
                        chunk = Chunk.read(ReadDataStream(f))
                        records = breakup_chunk(chunk, validate_crc=True)
                        for r in records:
                            if isinstance(r, Schema):
                                self.schemas[r.id] = r
                            elif isinstance(r, Channel):
                                self.channels[r.id] = r
                            elif isinstance(r, Message):
                                self._count(r)
                                n_msgs += 1
                        if any(isinstance(r, Message) for r in records):
                            self._chunks.append(_ChunkRef(pos, chunk.message_start_time,
                                                          chunk.message_end_time))
                    elif opcode == Opcode.DATA_END:
                        if not complete:
                            stop_reason = f"data section ends at byte {pos} but the summary " \
                                          "is incomplete"
                        break
                except Exception as exc:  # corrupt record content: keep what came before
                    stop_reason = f"unreadable {Opcode(opcode).name} record at byte {pos} ({exc})"
                    self.truncated = True
                    break
                pos = body + length
        if self.header is None:
            raise BagError(f"{self.path}: truncated MCAP file: no complete header record "
                           f"({size} bytes), nothing to recover")
        for cid in self.channels:
            self.counts.setdefault(cid, 0)
        if self.truncated:
            self.reason = (f"{self.path.name}: no summary/footer ({stop_reason}); recovered "
                           f"{len(self._chunks)} complete chunk(s), {n_msgs} message(s)")

    def _count(self, m: Message) -> None:
        self.counts[m.channel_id] = self.counts.get(m.channel_id, 0) + 1
        self.start_ns = m.log_time if self.start_ns is None else min(self.start_ns, m.log_time)
        self.end_ns = m.log_time if self.end_ns is None else max(self.end_ns, m.log_time)

    # -- batches --------------------------------------------------------------------
    def batches(self, channel_ids: set[int]) -> Iterator[tuple]:
        """(channel id, chunk offset, buffer, data starts, data sizes, log times, record
        offsets) per chunk and wanted channel, in write order.  Chunks without a wanted
        channel are skipped unread where the summary's chunk indexes tell which channels a
        chunk holds.  Messages outside chunks come last, chunk -1, with their file offsets
        as record offsets."""
        with open(self.path, "rb") as f:
            if self._complete and self._chunk_indexes:
                for ci in self._chunk_indexes:
                    wanted = [c for c in ci.message_index_offsets if c in channel_ids]
                    if not wanted:
                        continue
                    buf = self._chunk_records(f, ci.chunk_start_offset)
                    f.seek(ci.chunk_start_offset + ci.chunk_length)
                    index = f.read(ci.message_index_length)
                    base = ci.chunk_start_offset + ci.chunk_length
                    found = {c: _indexed(buf, index, ci.message_index_offsets[c] - base, c)
                             for c in wanted}
                    if any(v is None for v in found.values()):   # index unusable: walk the chunk
                        found = _walk(buf, set(wanted))
                    for c in wanted:
                        if c in found and found[c][0].size:
                            rec, log_time, size = found[c]
                            yield (c, ci.chunk_start_offset, buf, rec + _MESSAGE_DATA, size,
                                   log_time, rec)
                return
            for ref in sorted(self._chunks, key=lambda c: c.offset):
                buf = self._chunk_records(f, ref.offset)
                for c, (rec, log_time, size) in _walk(buf, channel_ids).items():
                    yield c, ref.offset, buf, rec + _MESSAGE_DATA, size, log_time, rec
        loose = [(pos, m) for _, pos, _, m in sorted(self._loose, key=lambda x: x[1])
                 if m.channel_id in channel_ids]
        for c in sorted({m.channel_id for _, m in loose}):
            ms = [(pos, m) for pos, m in loose if m.channel_id == c]
            sizes = np.array([len(m.data) for _, m in ms], dtype=np.int64)
            buf = np.frombuffer(b"".join(m.data for _, m in ms), dtype=np.uint8)
            start = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
            yield (c, -1, buf, start, sizes, np.array([m.log_time for _, m in ms], dtype=np.int64),
                   np.array([pos for pos, _ in ms], dtype=np.int64))

    @staticmethod
    def _chunk_records(f, offset: int) -> np.ndarray:
        """The decompressed records of the chunk record at file offset ``offset``."""
        f.seek(offset + _RECORD_HEAD.size)
        chunk = Chunk.read(ReadDataStream(f))
        if chunk.compression == "zstd":
            import zstandard
            data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise BagError(f"chunk at byte {offset}: unsupported compression "
                           f"{chunk.compression!r}")
        return np.frombuffer(data, dtype=np.uint8)

    # -- messages -------------------------------------------------------------------
    def messages(self, topics: set[str] | None, start_ns: int | None,
                 end_ns: int | None) -> Iterator[tuple[int, Channel, Schema | None, Message]]:
        def wanted(m: Message) -> bool:
            ch = self.channels.get(m.channel_id)
            return (ch is not None and (topics is None or ch.topic in topics)
                    and (start_ns is None or m.log_time >= start_ns)
                    and (end_ns is None or m.log_time < end_ns))

        def out(m: Message):
            ch = self.channels[m.channel_id]
            return m.log_time, ch, self.schemas.get(ch.schema_id), m

        if self._complete:
            with open(self.path, "rb") as f:
                reader = SeekingReader(f)
                topic_list = None if topics is None else list(topics)
                for schema, channel, m in reader.iter_messages(
                        topics=topic_list, log_time_order=True, starting_at=start_ns,
                        ending_before=end_ns):
                    yield m.log_time, channel, schema, m
            return
        # truncated: merge chunks by time, decompressing only overlapping ones
        chunks = sorted(self._chunks, key=lambda c: (c.start_ns, c.offset))
        heap: list[tuple[int, int, int, Message]] = [x for x in self._loose if wanted(x[3])]
        heapq.heapify(heap)
        i = 0
        with open(self.path, "rb") as f:
            while i < len(chunks) or heap:
                if i < len(chunks) and (not heap or chunks[i].start_ns <= heap[0][0]):
                    ref = chunks[i]
                    i += 1
                    if end_ns is not None and ref.start_ns >= end_ns:
                        continue
                    if start_ns is not None and ref.end_ns < start_ns:
                        continue
                    f.seek(ref.offset + _RECORD_HEAD.size)
                    chunk = Chunk.read(ReadDataStream(f))
                    for k, r in enumerate(breakup_chunk(chunk)):
                        if isinstance(r, Message) and wanted(r):
                            heapq.heappush(heap, (r.log_time, ref.offset, k, r))
                    continue
                yield out(heapq.heappop(heap)[3])


class BagReader:
    """Open a bag directory (metadata.yaml + .mcap files) or a single .mcap file.

    Attributes: ``path``, ``files`` (MCAP paths), ``metadata`` (the parsed
    rosbag2_bagfile_information, None if absent), ``topics`` (name -> TopicInfo),
    ``message_counts`` (name -> int), ``message_count``, ``start_ns``/``end_ns``,
    ``definitions`` (type -> full ros2msg text), ``truncated`` and ``reason``.

    An unreadable metadata.yaml (not UTF-8, not YAML, not rosbag2 metadata) is a
    BagError naming it; with ``without_metadata=True`` the directory's .mcap files are
    read instead and ``metadata_error`` says why (also in ``reason``).
    """

    def __init__(self, path: str | os.PathLike, *, recover: bool = True,
                 without_metadata: bool = False):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such bag (file or directory does not exist)")
        self.metadata: dict | None = None
        #: why metadata.yaml could not be used (the bag is then read from its .mcap files)
        self.metadata_error: str | None = None
        notes: list[str] = []
        if self.path.is_dir():
            meta = self.path / METADATA_FILE
            if meta.is_file():
                try:
                    self.metadata = read_metadata(meta)
                    if not isinstance(self.metadata["relative_file_paths"], list):
                        raise ValueError("relative_file_paths is not a list")
                except (ValueError, TypeError, OSError) as exc:  # UnicodeDecodeError too
                    self.metadata = None
                    self.metadata_error = f"{meta}: unreadable ({_reason(exc, meta)})"
                    if not without_metadata:
                        raise BagError(self.metadata_error) from None
                    files = sorted(self.path.glob("*.mcap"), key=_split_index)
                    if not files:
                        raise BagError(f"{self.metadata_error}, and no .mcap file beside it") \
                            from None
                    notes.append(f"{self.metadata_error}: read the .mcap file(s) without it")
            if self.metadata is not None:
                if self.metadata.get("storage_identifier") != "mcap":
                    storage = self.metadata.get("storage_identifier")
                    raise BagError(f"{self.path}: storage {storage!r} is not supported "
                                   "(only mcap)")
                files = [self.path / p for p in self.metadata["relative_file_paths"]]
                missing = [str(p) for p in files if not p.is_file()]
                if missing:
                    raise BagError(f"{self.path}: metadata.yaml lists missing file(s) "
                                   f"{', '.join(missing)}")
            elif self.metadata_error is None:
                files = sorted(self.path.glob("*.mcap"), key=_split_index)
                if not files:
                    raise BagError(f"{self.path}: empty bag directory (no metadata.yaml and no "
                                   ".mcap file)")
                notes.append("no metadata.yaml (the bag was not closed)")
        elif self.path.is_file():
            files = [self.path]
        else:
            raise BagError(f"{self.path}: neither a file nor a directory")
        self.files = files
        self._files = [_McapFile(p, recover) for p in files]
        self.truncated = any(f.truncated for f in self._files)
        reasons = [f.reason for f in self._files if f.reason]
        self.reason = "; ".join(notes + reasons) if self.truncated else (
            "; ".join(notes) or None)

        self.topics: dict[str, TopicInfo] = {}
        self.message_counts: dict[str, int] = {}
        self.definitions: dict[str, str] = {}
        for mf in self._files:
            for cid, ch in mf.channels.items():
                schema = mf.schemas.get(ch.schema_id)
                type_name = schema.name if schema else ""
                if schema is not None and schema.encoding == "ros2msg":
                    self.definitions.setdefault(type_name, schema.data.decode())
                if ch.topic not in self.topics:
                    try:
                        qos = tuple(qos_from_yaml(ch.metadata.get("offered_qos_profiles", "")))
                    except (ValueError, TypeError) as exc:
                        raise BagError(f"{mf.path}: topic {ch.topic}: bad offered_qos_profiles "
                                       f"({exc})") from None
                    self.topics[ch.topic] = TopicInfo(
                        ch.topic, type_name, qos, ch.message_encoding,
                        ch.metadata.get("topic_type_hash") or None)
                self.message_counts[ch.topic] = self.message_counts.get(ch.topic, 0) + \
                    mf.counts.get(cid, 0)
        starts = [f.start_ns for f in self._files if f.start_ns is not None]
        ends = [f.end_ns for f in self._files if f.end_ns is not None]
        self.start_ns = min(starts) if starts else 0
        self.end_ns = max(ends) if ends else 0
        self._decoders: dict[tuple[int, int], Any] = {}
        from mcap_ros2.decoder import DecoderFactory
        self._decoder_factory = DecoderFactory()

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns if self.message_count else 0

    @property
    def profile(self) -> str:
        return self._files[0].header.profile if self._files[0].header else ""

    def offered_qos(self, topic: str) -> tuple[QosProfile, ...]:
        return self.topics[topic].offered_qos_profiles

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order; optional topic filter and [start_ns, end_ns) window."""
        wanted = None if topics is None else set(topics)
        if wanted is not None:
            unknown = wanted - set(self.topics)
            if unknown:
                raise BagError(f"{self.path}: no topic(s) {', '.join(sorted(unknown))} in bag "
                               f"(has {', '.join(sorted(self.topics)) or 'none'})")
        streams = [f.messages(wanted, start_ns, end_ns) for f in self._files]
        merged = streams[0] if len(streams) == 1 else heapq.merge(*streams, key=lambda x: x[0])
        for log_time, channel, schema, m in merged:
            yield BagMessage(channel.topic, schema.name if schema else "", m.data, log_time,
                             m.publish_time, m.sequence)

    def batches(self, topics: Iterable[str], group_bytes: int = 64 << 20) -> Iterator[MessageBatch]:
        """The messages of ``topics`` as arrays, one :class:`MessageBatch` per topic and
        group of consecutive chunks (about ``group_bytes`` of decompressed records), in
        write order (not merged by log time: sort by ``log_time_ns``)."""
        wanted = set(topics)
        unknown = wanted - set(self.topics)
        if unknown:
            raise BagError(f"{self.path}: no topic(s) {', '.join(sorted(unknown))} in bag "
                           f"(has {', '.join(sorted(self.topics)) or 'none'})")
        for k, mf in enumerate(self._files):
            ids = {cid for cid, ch in mf.channels.items() if ch.topic in wanted}
            if not ids:
                continue
            group: list = []
            held = 0
            for item in mf.batches(ids):
                if group and item[2] is not group[-1][2]:          # a new chunk
                    held += group[-1][2].size
                    if held >= group_bytes:
                        yield from self._group(mf, k, group)
                        group, held = [], 0
                group.append(item)
            if group:
                yield from self._group(mf, k, group)

    @staticmethod
    def _group(mf: "_McapFile", k: int, group: list) -> Iterator[MessageBatch]:
        """One batch per channel of a group of (channel, chunk, buffer, ...) items."""
        buffers, base, at = [], {}, 0
        for item in group:
            if id(item[2]) not in base:
                base[id(item[2])] = at
                buffers.append(item[2])
                at += item[2].size
        buf = buffers[0] if len(buffers) == 1 else np.concatenate(buffers)
        for cid in dict.fromkeys(item[0] for item in group):
            items = [item for item in group if item[0] == cid]
            ch = mf.channels[cid]
            schema = mf.schemas.get(ch.schema_id)
            cat = lambda j: np.concatenate([x[j] for x in items])  # noqa: E731
            start = np.concatenate([x[3] + base[id(x[2])] for x in items])
            chunk = np.concatenate([np.full(x[3].size, x[1], dtype=np.int64) for x in items])
            yield MessageBatch(ch.topic, schema.name if schema else "", buf, start, cat(4),
                               cat(5), k, chunk, cat(6))

    def decode(self, message: BagMessage) -> Any:
        """Decode a message's CDR bytes (mcap_ros2 dynamic types; fields as in the .msg)."""
        key = message.type
        decoder = self._decoders.get(key)
        if decoder is None:
            text = self.definitions.get(message.type)
            if text is None:
                raise BagError(f"{self.path}: no ros2msg definition for {message.type!r}")
            schema = Schema(id=len(self._decoders) + 1, name=message.type, encoding="ros2msg",
                            data=text.encode())
            decoder = self._decoder_factory.decoder_for("cdr", schema)
            self._decoders[key] = decoder
        return decoder(message.data)

    def decoded(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                end_ns: int | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """Like :meth:`messages`, paired with the decoded message."""
        for m in self.messages(topics, start_ns, end_ns):
            yield m, self.decode(m)

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        pass

    def __repr__(self) -> str:
        state = f", truncated: {self.reason}" if self.truncated else ""
        return (f"BagReader({str(self.path)!r}: {self.message_count} messages on "
                f"{len(self.topics)} topics{state})")


def _indexed(buf: np.ndarray, index: bytes, at: int, channel: int):
    """(record offsets, log times, data sizes) of ``channel``'s messages in a chunk from its
    message index record at ``at`` in ``index``; None if the index does not fit the chunk."""
    head = _RECORD_HEAD.size + _INDEX_HEAD.size
    if at < 0 or at + head > len(index):
        return None
    opcode, _ = _RECORD_HEAD.unpack_from(index, at)
    cid, nbytes = _INDEX_HEAD.unpack_from(index, at + _RECORD_HEAD.size)
    if opcode != Opcode.MESSAGE_INDEX or cid != channel or nbytes % 16 or \
            at + head + nbytes > len(index):
        return None
    pairs = np.frombuffer(index, dtype="<u8", count=nbytes // 8, offset=at + head).reshape(-1, 2)
    rec = pairs[:, 1].astype(np.int64)
    if rec.size and (rec.min() < 0 or rec.max() + _MESSAGE_DATA > buf.size):
        return None
    length = read_at(buf, rec + 1, "<u8").astype(np.int64)
    log_time = read_at(buf, rec + _RECORD_HEAD.size + 6, "<u8").astype(np.int64)
    if not (np.all(buf[rec] == Opcode.MESSAGE) and np.all(read_at(buf, rec + 9, "<u2") == channel)
            and np.all(length >= _MESSAGE_HEAD.size)
            and np.all(rec + _RECORD_HEAD.size + length <= buf.size)):
        return None
    return rec, log_time, length - _MESSAGE_HEAD.size


def _walk(buf: np.ndarray, channel_ids: set[int]) -> dict:
    """channel id -> (record offsets, log times, data sizes) by walking a chunk's records."""
    data = buf.tobytes()
    out: dict[int, tuple[list, list, list]] = {}
    pos, end = 0, len(data)
    while pos + _RECORD_HEAD.size <= end:
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        body = pos + _RECORD_HEAD.size
        if body + length > end:
            break
        if opcode == Opcode.MESSAGE and length >= _MESSAGE_HEAD.size:
            cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, body)
            if cid in channel_ids:
                r = out.setdefault(cid, ([], [], []))
                r[0].append(pos)
                r[1].append(log_time)
                r[2].append(length - _MESSAGE_HEAD.size)
        pos = body + length
    return {c: tuple(np.array(a, dtype=np.int64) for a in v) for c, v in out.items()}


def _reason(exc: Exception, path: Path) -> str:
    """One line saying why a file could not be read (without a leading "path: ")."""
    if isinstance(exc, UnicodeDecodeError):
        return (f"not UTF-8 text: byte {exc.object[exc.start]:#04x} at offset {exc.start}")
    text = " ".join(str(exc).split())
    prefix = f"{path}: "
    text = text[len(prefix):] if text.startswith(prefix) else text
    return text if isinstance(exc, ValueError) else f"{type(exc).__name__}: {text}"


def _split_index(path: Path) -> tuple[int, str]:
    """Order NAME_0.mcap, NAME_1.mcap, ..., NAME_10.mcap numerically."""
    stem = path.stem
    head, _, tail = stem.rpartition("_")
    return (int(tail), head) if tail.isdigit() else (-1, stem)

