"""The telemetry log (``.tlog``): every MAVLink frame seen, as MAVProxy writes it.

Each record is the wall-clock time in microseconds since the Unix epoch as a
big-endian uint64, followed by the raw frame; pymavlink's ``mavutil`` and
``mavlogdump.py`` read it.

The records of one :meth:`TlogWriter.write_stamped` (what the launcher read
in one wake-up, each frame stamped when it arrived) go to the OS in one
``write`` (flushed, not fsynced), so a recorder killed with SIGKILL leaves
every record it had written, each one whole (tests/test_faults.py); what the
kill loses is what had not reached ``write`` yet (the launcher writes a batch
at least every 0.2 s: fleet.up.RECORD_WAIT_S). A power failure may lose what
the OS had not yet put on disk.
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from comms.mavlink_layout import HEADER_LEN, announced_length

_STAMP = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._file = path.open("wb")
        self._lock = threading.Lock()
        self.frames = 0

    def write_stamped(self, records: Sequence[tuple[float, bytes]]) -> None:
        """``(wall_time_s, frame)`` records, each stamped with its own time (when it arrived), in one write."""
        if not records:
            return
        data = b"".join(_STAMP.pack(int(wall_time_s * 1e6)) + frame for wall_time_s, frame in records)
        with self._lock:
            self._file.write(data)
            self._file.flush()
            self.frames += len(records)

    def close(self) -> None:
        with self._lock:
            self._file.close()


STAMP_BYTES = _STAMP.size


def records(data: bytes, offset: int = 0) -> Iterator[tuple[int, float, bytes]]:
    """The whole records of tlog bytes from ``offset``: (offset after it, wall stamp in s, the MAVLink 2 frame),
    up to the first that ``data`` ends inside (a tlog still being written)."""
    while offset + STAMP_BYTES + HEADER_LEN <= len(data):
        frame = offset + STAMP_BYTES
        size = announced_length(data, frame)
        if frame + size > len(data):
            return
        stamp_s = _STAMP.unpack_from(data, offset)[0] / 1e6
        offset = frame + size
        yield offset, stamp_s, data[frame:offset]

