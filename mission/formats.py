"""What the two mission file formats share: the x/y scale of a mission item by its frame,
number formatting that round-trips, reading a text file's bytes with a clear error, and
writing a file without ever leaving half of one.

MISSION_ITEM_INT carries x/y as integers: degE7 in the global frames, the value itself in
MAV_FRAME_MISSION (as QGroundControl and MAVSDK read a .plan), metres × 1e4 in the local
frames (common.xml). The file formats hold the float form (degrees, metres).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from mission.items import GLOBAL_FRAMES

MAX_FILE_BYTES = 16 * 1024 * 1024
"""Largest mission file read: a thousand-item mission is about 300 kB as .plan."""
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


class MissionFileError(ValueError):
    """A mission file that cannot be read or written; the message names the file and the
    line or field."""


def xy_scale(frame: int) -> float:
    """Integer x/y per file unit in this frame."""
    if frame in GLOBAL_FRAMES:
        return 1e7
    if frame == M.MAV_FRAME_MISSION:
        return 1.0
    return 1e4


def to_file_xy(value: int, frame: int) -> float | int:
    """x or y as the file holds it: degrees, or the MAV_FRAME_MISSION value unchanged."""
    scale = xy_scale(frame)
    return value if scale == 1.0 else value / scale


def from_file_xy(value: float, frame: int, is_x: bool, what: str) -> int:
    """x (latitude in a global frame) or y from the file, rounded to the integer
    MISSION_ITEM_INT sends; ValueError naming `what` when it is not finite, off the globe
    or outside int32."""
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, not {value}")
    if frame in GLOBAL_FRAMES:
        limit = 90.0 if is_x else 180.0
        if not -limit <= value <= limit:
            raise ValueError(f"{what} {value} outside -{limit:g}..{limit:g}")
    out = round(value * xy_scale(frame))
    if not INT32_MIN <= out <= INT32_MAX:
        raise ValueError(f"{what} {value} does not fit MISSION_ITEM_INT's int32")
    return out


def degrees_text(value: int) -> str:
    """degE7 as exact decimal degrees (seven places), so reading it back gives value."""
    sign = "-" if value < 0 else ""
    whole, frac = divmod(abs(value), 10_000_000)
    return f"{sign}{whole}.{frac:07d}"


def read_text(path: Path, error: type[MissionFileError] = MissionFileError) -> str:
    """A text file's contents as UTF-8 (a BOM is skipped), or `error` saying why not:
    missing, too large, empty, binary, or not UTF-8 (with the line)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise error(f"{path}: {len(data)} bytes, over the {MAX_FILE_BYTES} "
                               "a mission file may have")
    if not data.strip():
        raise error(f"{path}: the file is empty")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise error(f"{path}: binary data (a NUL byte at offset {nul}), "
                               "not a mission file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise error(
            f"{path}: line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 (a Latin-1 "
            "or other 8-bit file? save it as UTF-8)") from None


def write_text(path: Path, text: str, error: type[MissionFileError] = MissionFileError) -> None:
    """Write through a temporary file and rename, so a failure leaves any old file whole."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise error(f"{path}: cannot write: {exc.strerror or exc}") from None
