"""Telemetry log: every frame sent and received, in the format mavlogdump.py reads.

Each record is an 8-byte big-endian UTC timestamp in microseconds followed by the
raw MAVLink frame, as QGroundControl and MAVProxy write them.
"""

from __future__ import annotations

import struct
from pathlib import Path

from companion.clock import unix_time_us


class TelemetryLog:
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._f = open(path, "ab", buffering=64 * 1024)

    def write(self, frame: bytes) -> None:
        self._f.write(struct.pack(">Q", unix_time_us()) + frame)

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()
