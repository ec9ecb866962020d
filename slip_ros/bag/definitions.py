"""Full ROS 2 message definitions as rosbag2 (Jazzy) stores them in MCAP schemas.

Encoding ``ros2msg``: the ``.msg`` text of the root type, then for every type it
depends on (depth first, dependencies of one type in sorted order, each type once)
a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` text.  The
``.msg`` files are read from the ament share directories
(``<share>/<pkg>/msg/<Type>.msg``), exactly the files rosbag2's
LocalMessageDefinitionSource reads, so the text is byte-identical to a bag recorded
with ``ros2 bag record``.

Also here: the REP-2011 type hash (``RIHS01_...``) of a type, read from the
``<Type>.json`` type description the rosidl generators install beside the ``.msg``.

No rclpy import; only ament_index_python (pure Python) is needed, and only when a
definition is actually looked up.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

__all__ = [
    "DefinitionError",
    "SEPARATOR",
    "PRIMITIVE_TYPES",
    "MsgField",
    "parse_msg",
    "split_type",
    "msg_path",
    "full_definition",
    "type_hash",
    "first_field_type",
]

#: the delimiter line rosbag2 writes before every dependent definition
SEPARATOR = "=" * 80

#: field types that are not messages (``string<=N`` bounded strings are parsed separately)
PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)

_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
# "pkg/Type", "pkg/msg/Type", "Type", "string<=10", each optionally "[N]", "[<=N]", "[]"
_FIELD_TYPE = re.compile(
    rf"^(?P<base>{_NAME}(?:/{_NAME}){{0,2}})(?P<strbound><=\d+)?"
    r"(?P<array>\[(?:<=)?\d*\])?$"
)
_FIELD_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_CONSTANT_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


class DefinitionError(LookupError):
    """A message type name is malformed, its .msg file is missing, or it does not parse."""


@dataclass(frozen=True)
class MsgField:
    """One non-comment line of a .msg file.

    ``type`` is the base type as written (``"float64"``, ``"std_msgs/Header"``,
    ``"Point"``); ``array`` is ``""`` or the bracket text (``"[36]"``, ``"[]"``,
    ``"[<=3]"``); ``constant`` tells a ``TYPE NAME=VALUE`` line; ``value`` is the
    constant's value or the field's default value text (``None`` when absent).
    """

    type: str
    string_bound: str
    array: str
    name: str
    constant: bool
    value: str | None

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVE_TYPES


def split_type(type_name: str) -> tuple[str, str, str]:
    """``"nav_msgs/msg/Odometry"`` or ``"nav_msgs/Odometry"`` ->
    ``("nav_msgs", "msg", "Odometry")``."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise DefinitionError(
            f"message type {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'"
        )
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def _strip_comment(line: str) -> str:
    """Remove a trailing ``#`` comment that is not inside a quoted string value."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def parse_msg(text: str, where: str = "<msg>") -> list[MsgField]:
    """Parse .msg text into fields and constants; DefinitionError names the bad line."""
    fields: list[MsgField] = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw).strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) != 2:
            raise DefinitionError(f"{where}:{number}: expected 'TYPE NAME', got {raw!r}")
        type_text, rest = parts
        match = _FIELD_TYPE.match(type_text)
        if not match:
            raise DefinitionError(f"{where}:{number}: cannot parse field type {type_text!r}")
        base, strbound, array = (
            match.group("base"),
            match.group("strbound") or "",
            match.group("array") or "",
        )
        if strbound and base not in ("string", "wstring"):
            raise DefinitionError(
                f"{where}:{number}: only strings can be bounded, got {type_text!r}"
            )
        constant = False
        value = None
        name_part = rest
        eq = rest.find("=")
        if eq != -1:
            # constant, as rosidl reads it: NAME = VALUE (blanks allowed around '=')
            constant = True
            name_part, value = rest[:eq].strip(), rest[eq + 1 :].strip()
            if not _CONSTANT_NAME.match(name_part):
                raise DefinitionError(f"{where}:{number}: bad constant name {name_part!r}")
            if array:
                raise DefinitionError(f"{where}:{number}: constants cannot be arrays")
        else:
            pieces = rest.split(None, 1)
            name_part = pieces[0]
            value = pieces[1].strip() if len(pieces) == 2 else None
            if not _FIELD_NAME.match(name_part):
                raise DefinitionError(f"{where}:{number}: bad field name {name_part!r}")
        fields.append(MsgField(base, strbound, array, name_part, constant, value))
    return fields


def _dependency_name(field_type: str, package: str) -> str:
    """A non-primitive field type as rosbag2 names it: ``Type`` -> ``package/Type``."""
    return field_type if "/" in field_type else f"{package}/{field_type}"


@lru_cache(maxsize=None)
def msg_path(type_name: str) -> Path:
    """Path of the installed .msg file of a type (DefinitionError if not installed)."""
    package, namespace, name = split_type(type_name)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError as exc:  # pragma: no cover - ament_index_python ships with ROS 2
        raise DefinitionError(
            f"cannot look up {type_name!r}: ament_index_python is not installed ({exc})"
        ) from exc
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError) as exc:
        raise DefinitionError(
            f"cannot find the definition of {type_name!r}: package {package!r} is not in the "
            f"ament index (is AMENT_PREFIX_PATH set, is the package installed?)"
        ) from exc
    path = share / namespace / f"{name}.msg"
    if not path.is_file():
        raise DefinitionError(f"cannot find the definition of {type_name!r}: no file {path}")
    return path


@lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    # newline="" keeps the file's bytes exactly (rosbag2 copies the file verbatim)
    with open(msg_path(type_name), encoding="utf-8", newline="") as f:
        return f.read()


def _normalized(type_name: str) -> str:
    package, namespace, name = split_type(type_name)
    return f"{package}/{namespace}/{name}"


@lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """Complete ``ros2msg`` definition text of ``type_name`` (e.g. ``"nav_msgs/msg/Odometry"``).

    Identical to what rosbag2 Jazzy writes as the MCAP schema data.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionError(f"definition of {type_name!r} nests deeper than 50 levels")
        package = split_type(name)[0]
        text = _msg_text(name)
        fields = parse_msg(text, str(msg_path(name)))
        deps = sorted({_dependency_name(f.type, package) for f in fields if not f.is_primitive})
        out = text
        for dep in deps:
            key = _normalized(dep)
            if key in seen:
                continue
            seen.add(key)
            out += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep, depth - 1)
        return out

    return append(type_name, 50)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """REP-2011 hash ``RIHS01_<sha256 hex>`` of a type, from its installed type description."""
    path = msg_path(type_name).with_suffix(".json")
    if not path.is_file():
        raise DefinitionError(
            f"no type description {path} for {type_name!r} "
            "(needs a ROS 2 Iron or newer build of the package)"
        )
    with open(path, encoding="utf-8") as f:
        description = json.load(f)
    wanted = _normalized(type_name)
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return entry["hash_string"]
    raise DefinitionError(f"{path} lists no hash for {wanted!r}")


def first_field_type(type_name: str) -> str | None:
    """Normalized type (``pkg/msg/Type``) of the first non-constant field, None if primitive/none.

    Used to find a message's time stamp: it sits at CDR offset 4 when the first field is
    ``std_msgs/Header`` or ``builtin_interfaces/Time``.
    """
    package = split_type(type_name)[0]
    for field in parse_msg(_msg_text(type_name), str(msg_path(type_name))):
        if field.constant:
            continue
        if field.is_primitive or field.string_bound or field.array:
            return None
        return _normalized(_dependency_name(field.type, package))
    return None
