"""QGC WPL 110, the tab-separated mission text that MAVProxy (`wp load`), Mission Planner
and pymavlink's `mavwp` read and write — read and written.

One header line `QGC WPL 110`, then one line per item:
  seq  current  frame  command  param1  param2  param3  param4  x  y  z  autocontinue
x/y in degrees in the global frames (written with seven decimals, exactly the item's
degE7), the plain value in MAV_FRAME_MISSION. Other params are written as Python's
shortest round-trip repr, NaN as `nan` (which pymavlink's `float()` reads). pymavlink
skips `#` comment lines and blank lines; so does this reader. Errors name the line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from mission.formats import (
    MissionFileError,
    degrees_text,
    from_file_xy,
    read_text,
    to_file_xy,
    write_text,
    xy_scale,
)
from mission.items import MissionItem, MissionType, item

HEADER = "QGC WPL 110"
_FIELDS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
           "x (latitude)", "y (longitude)", "z (altitude)", "autocontinue")


class WplError(MissionFileError):
    """A WPL file that cannot be read or written; says which file and which line."""


def write_wpl(path: Path | str, items: Sequence[MissionItem]) -> None:
    """Write the items as QGC WPL 110. Nothing is written unless every item can be."""
    lines = [HEADER]
    for k, it in enumerate(items):
        if not isinstance(it, MissionItem):
            raise WplError(f"{path}: items[{k}]: a MissionItem, not {type(it).__name__}")
        values = (it.param1, it.param2, it.param3, it.param4, it.z)
        if any(math.isinf(v) for v in values):
            raise WplError(f"{path}: items[{k}]: an infinite param has no place in a mission")
        lines.append("\t".join((
            str(k), str(int(it.current)), str(it.frame), str(it.command),
            *(_number_text(v) for v in values[:4]),
            _xy_text(it.x, it.frame), _xy_text(it.y, it.frame), _number_text(it.z),
            str(int(it.autocontinue)))))
    write_text(Path(path), "\n".join(lines) + "\n", WplError)


def read_wpl(path: Path | str,
             mission_type: MissionType = MissionType.MISSION) -> list[MissionItem]:
    """Read a QGC WPL 110 file; WplError names the file and the line that is wrong."""
    text = read_text(Path(path), WplError)
    lines = text.splitlines()
    header = lines[0].strip()
    if header != HEADER:
        hint = (" (version 100 is the old layout; load and save it with QGroundControl)"
                if header.startswith("QGC WPL") else "")
        raise WplError(f"{path}: line 1: {header[:40]!r} is not {HEADER!r}{hint}")
    items: list[MissionItem] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        try:
            items.append(_parse(line, len(items), mission_type))
        except ValueError as exc:
            raise WplError(f"{path}: line {number}: {exc}") from None
    return items


def _parse(line: str, seq: int, mission_type: MissionType) -> MissionItem:
    fields = line.split()
    if len(fields) != len(_FIELDS):
        raise ValueError(f"{len(fields)} fields; a way-point line has {len(_FIELDS)} "
                         f"({', '.join(_FIELDS)})")
    ints = {}
    for index, (name, hi) in {0: ("seq", 0xFFFF), 1: ("current", 1), 2: ("frame", 0xFF),
                              3: ("command", 0xFFFF), 11: ("autocontinue", 1)}.items():
        try:
            v = int(fields[index])
        except ValueError:
            raise ValueError(f"field {index + 1} ({name}): {fields[index][:20]!r} is not a "
                             "whole number") from None
        if not 0 <= v <= hi:
            raise ValueError(f"field {index + 1} ({name}): {v} outside 0..{hi}")
        ints[name] = v
    if ints["seq"] != seq:
        raise ValueError(f"seq {ints['seq']}, expected {seq} (items numbered from 0 in order)")
    floats = []
    for index in range(4, 11):
        try:
            floats.append(float(fields[index]))
        except ValueError:
            raise ValueError(f"field {index + 1} ({_FIELDS[index]}): {fields[index][:20]!r} "
                             "is not a number") from None
    frame = ints["frame"]
    x = from_file_xy(floats[4], frame, True, f"field 9 ({_FIELDS[8]})")
    y = from_file_xy(floats[5], frame, False, f"field 10 ({_FIELDS[9]})")
    return item(seq, frame, ints["command"], *floats[:4], x, y, floats[6],
                current=ints["current"], autocontinue=ints["autocontinue"],
                mission_type=mission_type)


def _number_text(v: float) -> str:
    return "nan" if math.isnan(v) else repr(float(v))


def _xy_text(v: int, frame: int) -> str:
    if xy_scale(frame) == 1e7:
        return degrees_text(v)
    return repr(to_file_xy(v, frame))
