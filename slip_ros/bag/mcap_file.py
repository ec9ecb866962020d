"""One MCAP file of a bag: its schemas, channels and counts, its messages in log-time order
and its messages as arrays, chunk by chunk.

A complete file is read through its summary (mcap's SeekingReader).  A file whose writer
died (``kill -9``, power loss, full disk) has no summary and no footer: its records are
walked here, every complete chunk that decompresses and passes its CRC is kept, and the
walk stops at the first incomplete one (``truncated``; ``reason`` says where the file ends
and what was recovered).  For the arrays only the chunks holding a wanted channel are
decompressed and the messages found through the chunks' message indexes.
"""

from __future__ import annotations

import heapq
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import breakup_chunk

from .messages import BagError, read_at

__all__ = ["McapFile", "MCAP_MAGIC"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD = 1 + 8 + 8 + 8 + 4
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_MESSAGE_DATA = _RECORD_HEAD.size + _MESSAGE_HEAD.size  # record start -> message data
_INDEX_HEAD = struct.Struct("<HI")  # message index: channel id, entries' byte length


@dataclass
class _ChunkRef:
    offset: int  # file offset of the chunk record (opcode byte)
    start_ns: int
    end_ns: int


class McapFile:
    """One MCAP file: complete (summary read by mcap) or truncated (records scanned)."""

    def __init__(self, path: Path, recover: bool):
        self.path = path
        size = path.stat().st_size
        if size == 0:
            raise BagError(f"{path}: empty file (0 bytes)")
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise BagError(
                    f"{path}: not an MCAP file (starts with {head[:8]!r}, expected MCAP magic)"
                )
            f.seek(max(0, size - len(MCAP_MAGIC) - _FOOTER_RECORD))
            tail = f.read()
        complete = (
            size >= 2 * len(MCAP_MAGIC) + _FOOTER_RECORD
            and tail.endswith(MCAP_MAGIC)
            and tail[0] == Opcode.FOOTER
        )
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
                raise BagError(
                    f"{path}: truncated MCAP file (no footer: the writer did not "
                    f"finish it); open with recover=True to read what is complete"
                )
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
        if (
            summary is None
            or summary.statistics is None
            or (summary.statistics.message_count and not summary.chunk_indexes)
        ):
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
                    name = (
                        Opcode(opcode).name
                        if opcode in Opcode._value2member_map_
                        else f"opcode {opcode:#x}"
                    )
                    stop_reason = (
                        f"file ends inside a {name} record at byte {pos} "
                        f"({body + length - size} bytes missing)"
                    )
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
                            self._chunks.append(
                                _ChunkRef(pos, chunk.message_start_time, chunk.message_end_time)
                            )
                    elif opcode == Opcode.DATA_END:
                        if not complete:
                            stop_reason = (
                                f"data section ends at byte {pos} but the summary is incomplete"
                            )
                        break
                except Exception as exc:  # corrupt record content: keep what came before
                    stop_reason = f"unreadable {Opcode(opcode).name} record at byte {pos} ({exc})"
                    self.truncated = True
                    break
                pos = body + length
        if self.header is None:
            raise BagError(
                f"{self.path}: truncated MCAP file: no complete header record "
                f"({size} bytes), nothing to recover"
            )
        for cid in self.channels:
            self.counts.setdefault(cid, 0)
        if self.truncated:
            self.reason = (
                f"{self.path.name}: no summary/footer ({stop_reason}); recovered "
                f"{len(self._chunks)} complete chunk(s), {n_msgs} message(s)"
            )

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
                    found = {
                        c: _indexed(buf, index, ci.message_index_offsets[c] - base, c)
                        for c in wanted
                    }
                    if any(v is None for v in found.values()):  # index unusable: walk the chunk
                        found = _walk(buf, set(wanted))
                    for c in wanted:
                        if c in found and found[c][0].size:
                            rec, log_time, size = found[c]
                            yield (
                                c,
                                ci.chunk_start_offset,
                                buf,
                                rec + _MESSAGE_DATA,
                                size,
                                log_time,
                                rec,
                            )
                return
            for ref in sorted(self._chunks, key=lambda c: c.offset):
                buf = self._chunk_records(f, ref.offset)
                for c, (rec, log_time, size) in _walk(buf, channel_ids).items():
                    yield c, ref.offset, buf, rec + _MESSAGE_DATA, size, log_time, rec
        loose = [
            (pos, m)
            for _, pos, _, m in sorted(self._loose, key=lambda x: x[1])
            if m.channel_id in channel_ids
        ]
        for c in sorted({m.channel_id for _, m in loose}):
            ms = [(pos, m) for pos, m in loose if m.channel_id == c]
            sizes = np.array([len(m.data) for _, m in ms], dtype=np.int64)
            buf = np.frombuffer(b"".join(m.data for _, m in ms), dtype=np.uint8)
            start = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
            yield (
                c,
                -1,
                buf,
                start,
                sizes,
                np.array([m.log_time for _, m in ms], dtype=np.int64),
                np.array([pos for pos, _ in ms], dtype=np.int64),
            )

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
            raise BagError(f"chunk at byte {offset}: unsupported compression {chunk.compression!r}")
        return np.frombuffer(data, dtype=np.uint8)

    # -- messages -------------------------------------------------------------------
    def messages(
        self, topics: set[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[int, Channel, Schema | None, Message]]:
        def wanted(m: Message) -> bool:
            ch = self.channels.get(m.channel_id)
            return (
                ch is not None
                and (topics is None or ch.topic in topics)
                and (start_ns is None or m.log_time >= start_ns)
                and (end_ns is None or m.log_time < end_ns)
            )

        def out(m: Message):
            ch = self.channels[m.channel_id]
            return m.log_time, ch, self.schemas.get(ch.schema_id), m

        if self._complete:
            with open(self.path, "rb") as f:
                reader = SeekingReader(f)
                topic_list = None if topics is None else list(topics)
                for schema, channel, m in reader.iter_messages(
                    topics=topic_list,
                    log_time_order=True,
                    starting_at=start_ns,
                    ending_before=end_ns,
                ):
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


def _indexed(buf: np.ndarray, index: bytes, at: int, channel: int):
    """(record offsets, log times, data sizes) of ``channel``'s messages in a chunk from its
    message index record at ``at`` in ``index``; None if the index does not fit the chunk."""
    head = _RECORD_HEAD.size + _INDEX_HEAD.size
    if at < 0 or at + head > len(index):
        return None
    opcode, _ = _RECORD_HEAD.unpack_from(index, at)
    cid, nbytes = _INDEX_HEAD.unpack_from(index, at + _RECORD_HEAD.size)
    if (
        opcode != Opcode.MESSAGE_INDEX
        or cid != channel
        or nbytes % 16
        or at + head + nbytes > len(index)
    ):
        return None
    pairs = np.frombuffer(index, dtype="<u8", count=nbytes // 8, offset=at + head).reshape(-1, 2)
    rec = pairs[:, 1].astype(np.int64)
    if rec.size and (rec.min() < 0 or rec.max() + _MESSAGE_DATA > buf.size):
        return None
    length = read_at(buf, rec + 1, "<u8").astype(np.int64)
    log_time = read_at(buf, rec + _RECORD_HEAD.size + 6, "<u8").astype(np.int64)
    if not (
        np.all(buf[rec] == Opcode.MESSAGE)
        and np.all(read_at(buf, rec + 9, "<u2") == channel)
        and np.all(length >= _MESSAGE_HEAD.size)
        and np.all(rec + _RECORD_HEAD.size + length <= buf.size)
    ):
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
