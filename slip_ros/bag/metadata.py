"""rosbag2 ``metadata.yaml`` (version 9, ROS 2 Jazzy): build, write, read.

Layout as rosbag2's yaml-cpp emitter writes it (block style, two-space indent,
sequences indented under their key, ``""`` for empty strings, ``~`` for null).
All times are nanoseconds: ``starting_time.nanoseconds_since_epoch`` is the
smallest message log time, ``duration.nanoseconds`` = largest - smallest.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

__all__ = [
    "METADATA_FILE",
    "METADATA_VERSION",
    "ROS_DISTRO",
    "dump_yaml",
    "bag_metadata",
    "write_metadata",
    "read_metadata",
]

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"

_PLAIN = re.compile(r"^[A-Za-z0-9_./][A-Za-z0-9_./\-]*$")


def _scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, Mapping):  # only empty mappings reach here
        return "{}"
    if isinstance(value, (list, tuple)):
        return "[]"
    text = str(value)
    if _PLAIN.match(text) and yaml.safe_load(text) == text:
        return text
    return json.dumps(text)  # a JSON string is a valid double-quoted YAML scalar


def _block(value: Any, indent: int) -> list[str]:
    pad = " " * indent
    lines: list[str] = []
    if isinstance(value, Mapping):
        for key, item in value.items():
            if isinstance(item, (Mapping, list, tuple)) and item:
                lines.append(f"{pad}{key}:")
                lines += _block(item, indent + 2)
            else:
                lines.append(f"{pad}{key}: {_scalar(item)}")
    else:
        for item in value:
            if isinstance(item, (Mapping, list, tuple)) and item:
                sub = _block(item, indent + 2)
                sub[0] = f"{pad}- {sub[0][indent + 2 :]}"
                lines += sub
            else:
                lines.append(f"{pad}- {_scalar(item)}")
    return lines


def dump_yaml(value: Mapping | list) -> str:
    """Block-style YAML of nested dicts/lists/scalars, the way yaml-cpp lays it out."""
    if not value:
        return _scalar(value) + "\n"
    return "\n".join(_block(value, 0)) + "\n"


def bag_metadata(
    *,
    relative_file_paths: Iterable[str],
    files: Iterable[Mapping],
    topics: Iterable[Mapping],
    start_ns: int,
    end_ns: int,
    message_count: int,
    custom_data: Mapping[str, str] | None = None,
) -> dict:
    """The ``rosbag2_bagfile_information`` mapping.

    ``topics``: dicts with name, type, serialization_format, offered_qos_profiles (list of
    QoS dicts), type_description_hash, message_count.  ``files``: dicts with path,
    start_ns, end_ns, message_count.
    """

    def duration(a, b):
        return {"nanoseconds": max(0, int(b) - int(a)) if message_count else 0}

    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": duration(start_ns, end_ns),
        "starting_time": {"nanoseconds_since_epoch": int(start_ns) if message_count else 0},
        "message_count": int(message_count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": t["serialization_format"],
                    "offered_qos_profiles": list(t["offered_qos_profiles"]),
                    "type_description_hash": t["type_description_hash"],
                },
                "message_count": int(t["message_count"]),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(relative_file_paths),
        "files": [
            {
                "path": f["path"],
                "starting_time": {
                    "nanoseconds_since_epoch": int(f["start_ns"]) if f["message_count"] else 0
                },
                "duration": {
                    "nanoseconds": max(0, int(f["end_ns"]) - int(f["start_ns"]))
                    if f["message_count"]
                    else 0
                },
                "message_count": int(f["message_count"]),
            }
            for f in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }


def write_metadata(directory: str | os.PathLike, info: Mapping) -> Path:
    """Write ``directory/metadata.yaml`` atomically (temp file + rename)."""
    path = Path(directory) / METADATA_FILE
    tmp = path.with_name(METADATA_FILE + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(dump_yaml({"rosbag2_bagfile_information": info}))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_metadata(path: str | os.PathLike) -> dict:
    """Parse a metadata.yaml (file or bag directory) -> the rosbag2_bagfile_information dict."""
    path = Path(path)
    if path.is_dir():
        path = path / METADATA_FILE
    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rosbag2_bagfile_information"), dict):
        raise ValueError(f"{path}: no 'rosbag2_bagfile_information' mapping: not rosbag2 metadata")
    info = doc["rosbag2_bagfile_information"]
    for key in (
        "version",
        "storage_identifier",
        "relative_file_paths",
        "topics_with_message_count",
    ):
        if key not in info:
            raise ValueError(f"{path}: rosbag2 metadata lacks {key!r}")
    return info
