"""Write rosbag2-compatible bags (ROS 2 Jazzy layout, MCAP storage) without rclpy.

A bag is a directory ``NAME/`` holding ``NAME_0.mcap`` and, once closed,
``metadata.yaml`` (version 9).  The MCAP file is what rosbag2's MCAP storage plugin
writes: profile ``ros2``; one ``ros2msg`` schema per type whose data is the full
concatenated message definition (see :mod:`.definitions`); one ``cdr`` channel per
topic with metadata ``offered_qos_profiles`` (YAML string) and ``topic_type_hash``
(REP-2011 RIHS01 hash); messages in zstd-compressed chunks with message indexes; a
``rosbag2`` metadata record holding the serialized bag metadata; summary section with
schemas, channels, statistics, chunk and metadata indexes and summary offsets.

Message times are integer nanoseconds and are taken as given: ``log_time`` is what
rosbag2 calls the receive time stamp (bag order, replay timing, metadata times),
``publish_time`` its send time stamp.  slip_ros records ``log_time`` on the simulation
clock (see :mod:`slip_ros.nodes.recorder`), so ``starting_time`` in metadata.yaml is a
sim time, not a wall-clock date, exactly as ``ros2 bag record --use-sim-time``.

Crash safety: the file is written unbuffered, so every completed chunk is in the
operating system's hands at once; after ``kill -9`` the file (no summary, no
metadata.yaml) is readable up to the last complete chunk with
:class:`slip_ros.bag.reader.BagReader`.  A finished bag is never overwritten.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

from mcap import __version__ as _MCAP_VERSION
from mcap.writer import CompressionType, Writer

from .definitions import DefinitionError, full_definition, split_type, type_hash
from .metadata import bag_metadata, dump_yaml, write_metadata
from .qos import QosProfile, qos_to_yaml

__all__ = ["BagWriter", "TopicInfo", "BagSummary", "DEFAULT_CHUNK_SIZE", "COMPRESSIONS", "LIBRARY"]

#: rosbag2's MCAP default chunk size (libmcap McapWriterOptions::chunkSize), bytes
DEFAULT_CHUNK_SIZE = 768 * 1024
COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


def _library() -> str:
    try:
        from importlib.metadata import version

        ours = version("slip_ros")
    except Exception:  # not installed as a distribution (plain source checkout)
        ours = "source"
    return f"slip_ros-{ours}; mcap-python/{_MCAP_VERSION}"


LIBRARY = _library()


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag: name, type (``pkg/msg/Type``), offered QoS, type hash."""

    name: str
    type: str
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    serialization_format: str = "cdr"
    type_hash: str | None = None


@dataclass
class BagSummary:
    """What a closed bag holds (times in ns of the recording clock)."""

    path: Path
    mcap_path: Path
    message_count: int
    message_counts: dict[str, int]
    start_ns: int
    end_ns: int
    truncated: bool = False
    reason: str | None = None
    extra: dict = field(default_factory=dict)

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0


def _is_ns(value) -> bool:
    """An integer (not a bool) >= 0: a time stamp in ns."""
    return (
        type(value) is int or (isinstance(value, int) and not isinstance(value, bool))
    ) and value >= 0


class _UnbufferedFile:
    """File object for mcap.Writer that hands every write straight to the OS (kill -9 safe).

    Not an io.RawIOBase subclass on purpose: mcap.Writer would wrap that in a BufferedWriter.
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _check_custom_data(custom_data: Mapping) -> None:
    for key, value in custom_data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(f"custom_data must map str to str, got {key!r}: {value!r}")


def _check_name(topic: str) -> None:
    if (
        not isinstance(topic, str)
        or not topic.startswith("/")
        or topic.endswith("/")
        and topic != "/"
    ):
        raise ValueError(f"topic {topic!r} is not an absolute ROS topic name")


class BagWriter:
    """Write one rosbag2 bag directory.

    ``BagWriter("runs/slip_1", {"/slip/state": "nav_msgs/msg/Odometry"})`` creates
    ``runs/slip_1/slip_1_0.mcap``; it refuses (FileExistsError) if the directory already
    exists.  Add topics at construction (mapping name -> type, or :class:`TopicInfo`) or
    later with :meth:`add_topic`; :meth:`write` takes CDR bytes and ns times.
    :meth:`close` (idempotent, also on ``with`` exit) writes the summary and
    metadata.yaml.  Thread-safe: one lock around every write and the close.
    """

    def __init__(
        self,
        directory: str | os.PathLike,
        topics: Mapping[str, str] | Iterable[TopicInfo] = (),
        *,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        custom_data: Mapping[str, str] | None = None,
    ):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression {compression!r} is not one of {sorted(COMPRESSIONS)}")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1024:
            raise ValueError(f"chunk_size {chunk_size!r} must be an integer >= 1024 bytes")
        if custom_data is not None:
            _check_custom_data(custom_data)
        self.path = Path(directory)
        if self.path.name in ("", ".", ".."):
            raise ValueError(f"bag directory {str(directory)!r} has no name")
        if self.path.exists():
            raise FileExistsError(
                f"bag directory {self.path} already exists; refusing to "
                "overwrite it (choose a new output name)"
            )
        self.compression = compression
        self.chunk_size = chunk_size
        self.custom_data = dict(custom_data) if custom_data else None
        self._lock = threading.Lock()
        self._topics: dict[str, TopicInfo] = {}
        self._channel_ids: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._summary: BagSummary | None = None
        self._close_error: BaseException | None = None

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.mkdir()  # FileExistsError if another writer raced us here
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._file = _UnbufferedFile(self.mcap_path)
        self._mcap = Writer(
            self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression]
        )
        self._mcap.start(profile="ros2", library=LIBRARY)

        items = topics.items() if isinstance(topics, Mapping) else topics
        for item in items:
            if isinstance(item, TopicInfo):
                self.add_topic(
                    item.name,
                    item.type,
                    item.offered_qos_profiles,
                    serialization_format=item.serialization_format,
                    topic_type_hash=item.type_hash,
                )
            else:
                self.add_topic(*item)

    # -- topics -----------------------------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: Iterable[QosProfile] = (),
        *,
        serialization_format: str = "cdr",
        topic_type_hash: str | None = None,
    ) -> None:
        """Register a topic (schema + channel).  Re-adding it with the same type and QoS is a
        no-op, with another type or QoS a ValueError.  The type's .msg files must be installed."""
        _check_name(name)
        split_type(type_name)
        profiles = tuple(offered_qos_profiles)
        for p in profiles:
            if not isinstance(p, QosProfile):
                raise TypeError(f"offered QoS of {name} must be QosProfile, got {p!r}")
        with self._lock:
            self._check_open()
            if name in self._topics:
                known = self._topics[name]
                if known.type != type_name:
                    raise ValueError(
                        f"topic {name} already in the bag with type {known.type}, not {type_name}"
                    )
                if known.offered_qos_profiles != profiles:
                    raise ValueError(f"topic {name} already in the bag with other offered QoS")
                return
            if topic_type_hash is None:
                try:
                    topic_type_hash = type_hash(type_name)
                except DefinitionError:
                    topic_type_hash = None  # no type description installed: omit it
            schema_id = self._schema_ids.get(type_name)
            if schema_id is None:
                text = full_definition(type_name)
                schema_id = self._mcap.register_schema(type_name, "ros2msg", text.encode())
                self._schema_ids[type_name] = schema_id
            metadata = {"offered_qos_profiles": qos_to_yaml(profiles)}
            if topic_type_hash:
                metadata["topic_type_hash"] = topic_type_hash
            channel_id = self._mcap.register_channel(
                name, serialization_format, schema_id, metadata
            )
            self._topics[name] = TopicInfo(
                name, type_name, profiles, serialization_format, topic_type_hash
            )
            self._channel_ids[name] = channel_id
            self._counts[name] = 0

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return dict(self._topics)

    # -- messages ---------------------------------------------------------------------
    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialized message.  ``log_time_ns`` >= 0 (ns); ``publish_time_ns``
        defaults to ``log_time_ns``; ``sequence`` is stored modulo 2**32."""
        self.write_many(((topic, data, log_time_ns, publish_time_ns, sequence),))

    def write_many(self, records: Iterable[tuple]) -> None:
        """Append serialized messages, each record ``(topic, data, log_time_ns,
        publish_time_ns, sequence)`` as the arguments of :meth:`write`, under one lock.
        A bad record raises; the records before it are written."""
        with self._lock:
            self._check_open()
            add, counts, channels = self._mcap.add_message, self._counts, self._channel_ids
            start, end = self._start_ns, self._end_ns
            try:
                for topic, data, log_time_ns, publish_time_ns, sequence in records:
                    if not _is_ns(log_time_ns):
                        raise ValueError(
                            f"log_time_ns must be an integer >= 0 ns, got {log_time_ns!r}"
                        )
                    if publish_time_ns is None:
                        publish_time_ns = log_time_ns
                    elif not _is_ns(publish_time_ns):
                        raise ValueError(
                            f"publish_time_ns must be an integer >= 0 ns, got {publish_time_ns!r}"
                        )
                    if type(data) is not bytes:
                        if not isinstance(data, (bytes, bytearray, memoryview)):
                            raise TypeError(
                                "message data must be bytes (serialized CDR), got "
                                f"{type(data).__name__}"
                            )
                        data = bytes(data)
                    channel_id = channels.get(topic)
                    if channel_id is None:
                        raise KeyError(f"topic {topic!r} was not added to bag {self.path}")
                    add(channel_id, log_time_ns, data, publish_time_ns, int(sequence) & 0xFFFFFFFF)
                    counts[topic] += 1
                    if start is None or log_time_ns < start:
                        start = log_time_ns
                    if end is None or log_time_ns > end:
                        end = log_time_ns
            finally:
                self._start_ns, self._end_ns = start, end

    @property
    def message_counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    @property
    def closed(self) -> bool:
        return self._summary is not None

    def _check_open(self) -> None:
        if self._summary is not None or self._close_error is not None:
            raise RuntimeError(f"bag {self.path} is already closed")

    # -- closing ----------------------------------------------------------------------
    def _metadata(self) -> dict:
        count = sum(self._counts.values())
        start = self._start_ns or 0
        end = self._end_ns or 0
        name = self.mcap_path.name
        return bag_metadata(
            relative_file_paths=[name],
            files=[{"path": name, "start_ns": start, "end_ns": end, "message_count": count}],
            topics=[
                {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [p.to_dict() for p in t.offered_qos_profiles],
                    "type_description_hash": t.type_hash or "",
                    "message_count": self._counts[t.name],
                }
                for t in self._topics.values()
            ],
            start_ns=start,
            end_ns=end,
            message_count=count,
            custom_data=self.custom_data,
        )

    def close(self, custom_data: Mapping[str, str] | None = None) -> BagSummary:
        """Finish the MCAP file (summary, indexes) and write metadata.yaml.  Idempotent:
        later calls return the same summary.  ``custom_data`` (str -> str) is added to
        the constructor's, for what is only known at the end (e.g. the recorder's
        losses)."""
        if custom_data is not None:
            _check_custom_data(custom_data)
        with self._lock:
            if self._summary is not None:
                return self._summary
            if self._close_error is not None:
                raise RuntimeError(
                    f"closing bag {self.path} failed earlier: {self._close_error}"
                ) from self._close_error
            if custom_data:
                self.custom_data = {**(self.custom_data or {}), **custom_data}
            info = self._metadata()
            try:
                # rosbag2's MCAP plugin stores the bag metadata inside the file as well
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(info)})
                self._mcap.finish()
                self._file.fsync()
                self._file.close()
                write_metadata(self.path, info)
            except BaseException as exc:
                self._close_error = exc
                self._file.close()
                raise
            self._summary = BagSummary(
                path=self.path,
                mcap_path=self.mcap_path,
                message_count=info["message_count"],
                message_counts=dict(self._counts),
                start_ns=self._start_ns or 0,
                end_ns=self._end_ns or 0,
            )
            return self._summary

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
