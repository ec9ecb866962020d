"""What a bag reader hands out: one message (BagMessage), the messages of one topic as
arrays (MessageBatch, read through read_at), and BagError when a bag cannot be read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BagError", "BagMessage", "MessageBatch", "read_at"]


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


@dataclass(frozen=True)
class MessageBatch:
    """Messages of one topic from consecutive chunks of one file: message i's CDR bytes
    are ``buffer[start[i]:start[i] + size[i]]``.  ``chunk`` is the file offset of each
    message's chunk and ``record`` the offset of its record in the chunk (chunk -1:
    messages outside chunks, record = file offset); (``file``, ``chunk``, ``record``)
    orders messages as written."""

    topic: str
    type: str
    buffer: np.ndarray  # uint8, the decompressed chunk records (or loose messages)
    start: np.ndarray  # int64
    size: np.ndarray  # int64
    log_time_ns: np.ndarray  # int64
    file: int  # index of the .mcap file in the bag
    chunk: np.ndarray  # int64, file offset of the chunk record
    record: np.ndarray  # int64

    def __len__(self) -> int:
        return int(self.start.size)

    def data(self, i: int) -> bytes:
        """The CDR bytes of message i."""
        a = int(self.start[i])
        return self.buffer[a : a + int(self.size[i])].tobytes()


def read_at(buf: np.ndarray, pos: np.ndarray, dtype: str) -> np.ndarray:
    """Values of a little-endian numpy ``dtype`` (e.g. '<u4', '<f8') at byte positions
    ``pos`` of the uint8 array ``buf`` (unaligned reads; every pos + size <= len(buf))."""
    dt = np.dtype(dtype)
    pos = np.asarray(pos, dtype=np.int64)
    if pos.size == 0:
        return np.empty(0, dtype=dt)
    return buf[pos[:, None] + np.arange(dt.itemsize)].view(dt)[:, 0]
