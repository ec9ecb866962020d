"""The fields the analysis uses, read with numpy straight from the CDR bytes of a batch.

Every message of a :class:`slip_ros.bag.MessageBatch` is walked at once: a cursor holds
one byte offset per message and moves over the layout of the type (XCDR1 as ROS 2
writes it: a 4-byte encapsulation header, then each primitive aligned to its size
relative to the end of that header; strings and sequences prefixed with a uint32
count, a string's count including its NUL; an empty sequence adds no alignment).
Only little-endian plain CDR (encapsulation 0x0001) is read here; a message in another
encapsulation, or one whose counts run past its end, is marked not read (``ok`` False)
for the caller to decode by other means.

The few variable-layout messages (std_msgs/String, diagnostic_msgs/DiagnosticArray: a
handful per stride) are walked one by one with :mod:`struct` instead.

Each reader returns (columns, ok): a dict of numpy arrays with one entry per message
(values undefined where ``ok`` is False) and the bool mask of the messages read.
Stamps are builtin_interfaces/Time as (sec, nanosec).
"""

from __future__ import annotations

import struct

import numpy as np

from ..bag.messages import MessageBatch, read_at

__all__ = [
    "odometry",
    "wrench_stamped",
    "joint_state",
    "float64",
    "string",
    "diagnostic_array",
    "READERS",
]

_CDR_LE = (0x00, 0x01)


class _Cursor:
    """Per-message offsets into the CDR bodies of a batch, with bounds checks."""

    def __init__(self, batch: MessageBatch):
        self.buf = batch.buffer
        self.base = batch.start + 4  # body starts after the header
        self.end = batch.size - 4  # body length
        head = batch.size >= 4
        first = np.where(head, batch.start, 0)
        self.ok = (
            head
            & (self.buf[first] == _CDR_LE[0])
            & (self.buf[np.minimum(first + 1, self.buf.size - 1)] == _CDR_LE[1])
        )
        self.off = np.zeros(len(batch), dtype=np.int64)

    def align(self, size: int, where=None) -> None:
        aligned = (self.off + size - 1) // size * size
        self.off = aligned if where is None else np.where(where, aligned, self.off)

    def skip(self, nbytes, where=None) -> None:
        self.off = self.off + (nbytes if where is None else np.where(where, nbytes, 0))
        self.ok &= self.off <= self.end

    def read(self, dtype: str, where=None) -> np.ndarray:
        """One primitive at each message's offset (aligned first); where: only those."""
        size = np.dtype(dtype).itemsize
        self.align(size, where)
        fits = self.off + size <= self.end
        use = self.ok & fits if where is None else self.ok & fits & where
        self.ok &= fits if where is None else (fits | ~where)
        value = read_at(self.buf, np.where(use, self.base + self.off, 0), dtype)
        self.skip(size, where)
        return value

    def count(self, min_item: int, where=None) -> np.ndarray:
        """A sequence/string length (uint32); more items than the rest could hold: not ok."""
        n = self.read("<u4", where).astype(np.int64)
        room = (self.end - self.off) // max(min_item, 1)
        bad = n > room if where is None else (n > room) & where
        self.ok &= ~bad
        return np.where(self.ok, n, 0)

    def string(self, where=None) -> np.ndarray:
        """Skip a string; returns each message's (count, byte offset of its text)."""
        n = self.count(1, where)
        at = self.base + self.off
        self.skip(n, where)
        return n, at

    def header(self):
        """std_msgs/Header: the stamp (sec, nanosec); frame_id skipped."""
        sec = self.read("<i4")
        nanosec = self.read("<u4")
        self.string()
        return sec, nanosec

    def doubles(self, n, where=None) -> np.ndarray:
        """Skip a float64[] of n items; returns the byte offset of its first item."""
        nonempty = n > 0 if where is None else (n > 0) & where
        self.align(8, nonempty)
        at = self.base + self.off
        self.skip(8 * n, where)
        return at


def odometry(batch: MessageBatch):
    """nav_msgs/Odometry: stamp, pose.position x/z, pose.orientation y/w, twist.linear x/z."""
    c = _Cursor(batch)
    sec, nanosec = c.header()
    c.string()  # child_frame_id
    px, _, pz = (c.read("<f8") for _ in range(3))
    _, qy, _, qw = (c.read("<f8") for _ in range(4))
    c.skip(36 * 8)  # pose covariance (8-aligned here)
    vx, _, vz = (c.read("<f8") for _ in range(3))
    c.skip(3 * 8 + 36 * 8)  # angular, twist covariance
    return {
        "sec": sec,
        "nanosec": nanosec,
        "x": px,
        "z": pz,
        "qy": qy,
        "qw": qw,
        "vx": vx,
        "vz": vz,
    }, c.ok


def wrench_stamped(batch: MessageBatch):
    """geometry_msgs/WrenchStamped: stamp, wrench.force x/z."""
    c = _Cursor(batch)
    sec, nanosec = c.header()
    fx, _, fz = (c.read("<f8") for _ in range(3))
    c.skip(3 * 8)  # torque
    return {"sec": sec, "nanosec": nanosec, "fx": fx, "fz": fz}, c.ok


def joint_state(batch: MessageBatch, joint: str = "leg_length", angle_joint: str = "leg_angle"):
    """sensor_msgs/JointState: stamp, the position and effort of ``joint`` (``has``: the
    message names it and has its position and effort) and the position of ``angle_joint``
    (``angle``); ``has_length`` / ``has_angle``: the joint is named and has a position;
    ``names`` / ``positions``: the number of joint names and of positions.  Where a
    name occurs twice the first counts (a command naming a joint twice is told by
    ``names``)."""
    c = _Cursor(batch)
    sec, nanosec = c.header()
    names = c.count(5)  # a string takes >= 5 bytes
    keys = [np.frombuffer(j.encode() + b"\0", dtype=np.uint8) for j in (joint, angle_joint)]
    index = [np.full(len(batch), -1, dtype=np.int64) for _ in keys]
    for j in range(int(names.max()) if names.size else 0):
        active = c.ok & (names > j)
        n, at = c.string(active)
        for key, found in zip(keys, index, strict=True):
            same = active & c.ok & (n == key.size) & (found < 0)
            if same.any():
                rows = np.flatnonzero(same)
                text = c.buf[at[rows, None] + np.arange(key.size)]
                found[rows[np.all(text == key, axis=1)]] = j
    length_at, angle_at = index
    n_pos = c.count(8)
    at_pos = c.doubles(n_pos)
    n_vel = c.count(8)
    c.doubles(n_vel)
    n_eff = c.count(8)
    at_eff = c.doubles(n_eff)
    has_length = c.ok & (length_at >= 0) & (length_at < n_pos)
    has = has_length & (length_at < n_eff)
    has_angle = c.ok & (angle_at >= 0) & (angle_at < n_pos)
    i, a = np.maximum(length_at, 0), np.maximum(angle_at, 0)
    position = read_at(c.buf, np.where(has_length, at_pos + 8 * i, 0), "<f8")
    effort = read_at(c.buf, np.where(has, at_eff + 8 * i, 0), "<f8")
    angle = read_at(c.buf, np.where(has_angle, at_pos + 8 * a, 0), "<f8")
    zero = np.zeros(len(batch))
    return {
        "sec": sec,
        "nanosec": nanosec,
        "position": np.where(has_length, position, zero),
        "effort": np.where(has, effort, zero),
        "has": has,
        "angle": np.where(has_angle, angle, zero),
        "has_angle": has_angle,
        "has_length": has_length,
        "names": names,
        "positions": n_pos,
    }, c.ok


def float64(batch: MessageBatch):
    """std_msgs/Float64: data."""
    c = _Cursor(batch)
    return {"data": c.read("<f8")}, c.ok


class _Walk:
    """One message's CDR body, read in order (struct); IndexError past its end."""

    _U32 = struct.Struct("<I")
    _I32 = struct.Struct("<i")

    def __init__(self, view: memoryview, start: int, size: int):
        if size < 4 or tuple(view[start : start + 2]) != _CDR_LE:
            raise IndexError("not little-endian plain CDR")
        self.view, self.base, self.end, self.off = view, start + 4, start + size, 0

    def _take(self, n: int, align: int) -> int:
        self.off = (self.off + align - 1) // align * align
        at = self.base + self.off
        if at + n > self.end:
            raise IndexError("past the end of the message")
        self.off += n
        return at

    def u32(self) -> int:
        return self._U32.unpack_from(self.view, self._take(4, 4))[0]

    def i32(self) -> int:
        return self._I32.unpack_from(self.view, self._take(4, 4))[0]

    def u8(self) -> int:
        return self.view[self._take(1, 1)]

    def string(self) -> str:
        # u32 length (4-aligned), then n bytes with the NUL: one step, the hot path of
        # DiagnosticArray (some 20 strings a message)
        off = (self.off + 3) & ~3
        at = self.base + off + 4
        if at > self.end:
            raise IndexError("past the end of the message")
        n = self._U32.unpack_from(self.view, at - 4)[0]
        if at + n > self.end:
            raise IndexError("past the end of the message")
        self.off = off + 4 + n
        return str(self.view[at : at + max(n - 1, 0)], "utf-8")  # without the NUL


def _walked(batch: MessageBatch, read, columns: tuple):
    view = memoryview(batch.buffer)
    out = {name: np.empty(len(batch), dtype=object) for name in columns}
    ok = np.zeros(len(batch), dtype=bool)
    for i, (a, n) in enumerate(zip(batch.start.tolist(), batch.size.tolist(), strict=True)):
        try:
            values = read(_Walk(view, a, n))
        except (IndexError, UnicodeDecodeError, struct.error):
            continue
        for name, v in zip(columns, values, strict=True):
            out[name][i] = v
        ok[i] = True
    return out, ok


def string(batch: MessageBatch):
    """std_msgs/String: data (str)."""
    return _walked(batch, lambda w: (w.string(),), ("data",))


def _diagnostics(w: _Walk):
    sec, nanosec = w.i32(), w.u32()
    w.string()  # frame_id
    statuses = []
    for _ in range(w.u32()):
        level, name, message = w.u8(), w.string(), w.string()
        w.string()  # hardware_id
        values = tuple((w.string(), w.string()) for _ in range(w.u32()))
        statuses.append((level, name, message, values))
    return sec, nanosec, tuple(statuses)


def diagnostic_array(batch: MessageBatch):
    """diagnostic_msgs/DiagnosticArray: stamp and status, tuples (level, name, message,
    ((key, value), ...)) (hardware_id skipped)."""
    return _walked(batch, _diagnostics, ("sec", "nanosec", "status"))


#: message type -> reader
READERS = {
    "nav_msgs/msg/Odometry": odometry,
    "geometry_msgs/msg/WrenchStamped": wrench_stamped,
    "sensor_msgs/msg/JointState": joint_state,
    "std_msgs/msg/Float64": float64,
    "std_msgs/msg/String": string,
    "diagnostic_msgs/msg/DiagnosticArray": diagnostic_array,
}
