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
footer; it is recovered as far as its chunks are complete (:mod:`.mcap_file`):
:attr:`BagReader.truncated` is True and :attr:`BagReader.reason` says where the file
ends and what was recovered.  Pass ``recover=False`` to get a BagError instead.
"""

from __future__ import annotations

import heapq
import os
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np
from mcap.records import Schema

from .mcap_file import McapFile
from .messages import BagError, BagMessage, MessageBatch
from .metadata import METADATA_FILE, read_metadata
from .qos import QosProfile, qos_from_yaml
from .writer import TopicInfo

__all__ = ["BagReader"]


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

    def __init__(
        self, path: str | os.PathLike, *, recover: bool = True, without_metadata: bool = False
    ):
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
                        raise BagError(
                            f"{self.metadata_error}, and no .mcap file beside it"
                        ) from None
                    notes.append(f"{self.metadata_error}: read the .mcap file(s) without it")
            if self.metadata is not None:
                if self.metadata.get("storage_identifier") != "mcap":
                    storage = self.metadata.get("storage_identifier")
                    raise BagError(f"{self.path}: storage {storage!r} is not supported (only mcap)")
                files = [self.path / p for p in self.metadata["relative_file_paths"]]
                missing = [str(p) for p in files if not p.is_file()]
                if missing:
                    raise BagError(
                        f"{self.path}: metadata.yaml lists missing file(s) {', '.join(missing)}"
                    )
            elif self.metadata_error is None:
                files = sorted(self.path.glob("*.mcap"), key=_split_index)
                if not files:
                    raise BagError(
                        f"{self.path}: empty bag directory (no metadata.yaml and no .mcap file)"
                    )
                notes.append("no metadata.yaml (the bag was not closed)")
        elif self.path.is_file():
            files = [self.path]
        else:
            raise BagError(f"{self.path}: neither a file nor a directory")
        self.files = files
        self._files = [McapFile(p, recover) for p in files]
        self.truncated = any(f.truncated for f in self._files)
        reasons = [f.reason for f in self._files if f.reason]
        self.reason = "; ".join(notes + reasons) if self.truncated else ("; ".join(notes) or None)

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
                        raise BagError(
                            f"{mf.path}: topic {ch.topic}: bad offered_qos_profiles ({exc})"
                        ) from None
                    self.topics[ch.topic] = TopicInfo(
                        ch.topic,
                        type_name,
                        qos,
                        ch.message_encoding,
                        ch.metadata.get("topic_type_hash") or None,
                    )
                self.message_counts[ch.topic] = self.message_counts.get(
                    ch.topic, 0
                ) + mf.counts.get(cid, 0)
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

    def messages(
        self,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[BagMessage]:
        """Messages in log-time order; optional topic filter and [start_ns, end_ns) window."""
        wanted = None if topics is None else set(topics)
        if wanted is not None:
            unknown = wanted - set(self.topics)
            if unknown:
                raise BagError(
                    f"{self.path}: no topic(s) {', '.join(sorted(unknown))} in bag "
                    f"(has {', '.join(sorted(self.topics)) or 'none'})"
                )
        streams = [f.messages(wanted, start_ns, end_ns) for f in self._files]
        merged = streams[0] if len(streams) == 1 else heapq.merge(*streams, key=lambda x: x[0])
        for log_time, channel, schema, m in merged:
            yield BagMessage(
                channel.topic,
                schema.name if schema else "",
                m.data,
                log_time,
                m.publish_time,
                m.sequence,
            )

    def batches(self, topics: Iterable[str], group_bytes: int = 64 << 20) -> Iterator[MessageBatch]:
        """The messages of ``topics`` as arrays, one :class:`MessageBatch` per topic and
        group of consecutive chunks (about ``group_bytes`` of decompressed records), in
        write order (not merged by log time: sort by ``log_time_ns``)."""
        wanted = set(topics)
        unknown = wanted - set(self.topics)
        if unknown:
            raise BagError(
                f"{self.path}: no topic(s) {', '.join(sorted(unknown))} in bag "
                f"(has {', '.join(sorted(self.topics)) or 'none'})"
            )
        for k, mf in enumerate(self._files):
            ids = {cid for cid, ch in mf.channels.items() if ch.topic in wanted}
            if not ids:
                continue
            group: list = []
            held = 0
            for item in mf.batches(ids):
                if group and item[2] is not group[-1][2]:  # a new chunk
                    held += group[-1][2].size
                    if held >= group_bytes:
                        yield from self._group(mf, k, group)
                        group, held = [], 0
                group.append(item)
            if group:
                yield from self._group(mf, k, group)

    @staticmethod
    def _group(mf: McapFile, k: int, group: list) -> Iterator[MessageBatch]:
        """One batch per channel of a group of (channel, chunk, buffer, ...) items."""
        buffers, base, at = [], {}, 0
        for item in group:
            if id(item[2]) not in base:
                base[id(item[2])] = at
                buffers.append(item[2])
                at += item[2].size
        buf = buffers[0] if len(buffers) == 1 else np.concatenate(buffers)

        def cat(items: list, j: int) -> np.ndarray:
            return np.concatenate([x[j] for x in items])

        for cid in dict.fromkeys(item[0] for item in group):
            items = [item for item in group if item[0] == cid]
            ch = mf.channels[cid]
            schema = mf.schemas.get(ch.schema_id)
            start = np.concatenate([x[3] + base[id(x[2])] for x in items])
            chunk = np.concatenate([np.full(x[3].size, x[1], dtype=np.int64) for x in items])
            yield MessageBatch(
                ch.topic,
                schema.name if schema else "",
                buf,
                start,
                cat(items, 4),
                cat(items, 5),
                k,
                chunk,
                cat(items, 6),
            )

    def decode(self, message: BagMessage) -> Any:
        """Decode a message's CDR bytes (mcap_ros2 dynamic types; fields as in the .msg)."""
        key = message.type
        decoder = self._decoders.get(key)
        if decoder is None:
            text = self.definitions.get(message.type)
            if text is None:
                raise BagError(f"{self.path}: no ros2msg definition for {message.type!r}")
            schema = Schema(
                id=len(self._decoders) + 1,
                name=message.type,
                encoding="ros2msg",
                data=text.encode(),
            )
            decoder = self._decoder_factory.decoder_for("cdr", schema)
            self._decoders[key] = decoder
        return decoder(message.data)

    def decoded(
        self,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[BagMessage, Any]]:
        """Like :meth:`messages`, paired with the decoded message."""
        for m in self.messages(topics, start_ns, end_ns):
            yield m, self.decode(m)

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        pass

    def __repr__(self) -> str:
        state = f", truncated: {self.reason}" if self.truncated else ""
        return (
            f"BagReader({str(self.path)!r}: {self.message_count} messages on "
            f"{len(self.topics)} topics{state})"
        )


def _reason(exc: Exception, path: Path) -> str:
    """One line saying why a file could not be read (without a leading "path: ")."""
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8 text: byte {exc.object[exc.start]:#04x} at offset {exc.start}"
    text = " ".join(str(exc).split())
    prefix = f"{path}: "
    text = text[len(prefix) :] if text.startswith(prefix) else text
    return text if isinstance(exc, ValueError) else f"{type(exc).__name__}: {text}"


def _split_index(path: Path) -> tuple[int, str]:
    """Order NAME_0.mcap, NAME_1.mcap, ..., NAME_10.mcap numerically."""
    stem = path.stem
    head, _, tail = stem.rpartition("_")
    return (int(tail), head) if tail.isdigit() else (-1, stem)
