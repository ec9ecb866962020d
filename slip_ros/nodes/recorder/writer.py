"""The recorder's writer thread: batches of records from the intake into the bag.

The intake puts ``("topic", name, type, offers, type_hash)`` (a channel, before its
first message) and ``("msgs", [(topic, data, log_time, publish_time, sequence), ...])``
on a queue; this thread writes them with :class:`slip_ros.bag.BagWriter`, so slow disk
or chunk compression never blocks the intake.  A write error (disk full, ...) stops
the writing: later batches are counted as not written and the error is reported at
close.
"""

from __future__ import annotations

import os
import queue
import threading
from typing import Mapping

from slip_ros.bag import BagSummary, BagWriter

__all__ = ["WriterThread"]


class WriterThread:
    """Write queued batches into the bag ``path`` in a thread of its own.

    ``compression`` (zstd | none) and ``chunk_size`` (bytes) are the MCAP file's; the bag
    directory is created at once (FileExistsError: it exists).
    """

    def __init__(self, path: str | os.PathLike, compression: str, chunk_size: int):
        self.writer = BagWriter(path, compression=compression, chunk_size=chunk_size)
        self.queue: queue.SimpleQueue = queue.SimpleQueue()
        self.error: BaseException | None = None
        self.dropped_after_error = 0
        self.written = 0
        self._thread = threading.Thread(target=self._loop, name="recorder-writer", daemon=True)
        self._thread.start()

    def put_topic(self, name: str, type_name: str, offers, type_hash) -> None:
        self.queue.put(("topic", name, type_name, offers, type_hash))

    def put_messages(self, batch: list[tuple]) -> None:
        self.queue.put(("msgs", batch))

    def finish(self) -> None:
        """Write what is queued, then end the thread (the bag stays open)."""
        self.queue.put(None)
        self._thread.join()

    def close(self, custom_data: Mapping[str, str]) -> BagSummary:
        """Close the bag (summary, indexes, metadata.yaml with ``custom_data``), after
        :meth:`finish`."""
        return self.writer.close(custom_data=custom_data)

    def _loop(self) -> None:
        writer = self.writer
        while True:
            item = self.queue.get()
            if item is None:
                return
            batch = item[1] if item[0] == "msgs" else ()
            if self.error is not None:
                self.dropped_after_error += len(batch)
                continue
            try:
                if item[0] == "msgs":
                    writer.write_many(batch)
                    self.written += len(batch)
                else:
                    _, name, type_name, offers, type_hash = item
                    writer.add_topic(name, type_name, offers, topic_type_hash=type_hash)
            except Exception as exc:  # disk full, bad type...: stop writing, report at close
                self.error = exc
                if batch:
                    written = sum(writer.message_counts.values()) - self.written
                    self.dropped_after_error += len(batch) - written
