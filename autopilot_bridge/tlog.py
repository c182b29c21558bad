"""Telemetry log: every frame sent and received, in the format mavlogdump.py reads.

Each record is an 8-byte big-endian UTC timestamp in microseconds followed by the
raw MAVLink frame, as QGroundControl and MAVProxy write them. A log that cannot be
written (a full disk, a pulled SD card) stops logging and says so once: it never
stops the boat.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path

from companion.clock import unix_time_us

log = logging.getLogger(__name__)


class TelemetryLog:
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._f = open(path, "ab", buffering=64 * 1024)
        self.failure: str | None = None
        """Why logging stopped, once it has; the router reports it as a link notice."""

    def write(self, frame: bytes) -> None:
        if self.failure is None:
            self._guard(lambda: self._f.write(struct.pack(">Q", unix_time_us()) + frame))

    def flush(self) -> None:
        if self.failure is None:
            self._guard(self._f.flush)

    def _guard(self, action) -> None:  # type: ignore[no-untyped-def]
        try:
            action()
        except (OSError, ValueError) as e:
            self.failure = f"tlog {self.path.name}: {getattr(e, 'strerror', None) or e}; stopped"
            log.error("%s", self.failure)

    def close(self) -> None:
        try:
            self._f.close()
        except OSError as e:
            log.error("tlog %s: %s", self.path, e.strerror or e)
