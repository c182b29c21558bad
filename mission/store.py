"""The vehicle's stored mission, fence and rally lists; they survive a restart.

The file is JSON: `{"format": 2, "mission": [...], "fence": [...], "rally": [...]}`.
Every item is checked on load exactly as an upload is (`check_item`, `check_plan`),
so a file edited by hand or damaged on disk can never hand the executor an item a
GCS could not have uploaded. A bad file is set aside and the backup loaded (see
`params.atomic`). Lists change in memory only after the file was written.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from pathlib import Path

from mission.items import MissionItem, MissionResult, MissionType, check_item, check_plan
from params.atomic import Notice, load_state, probe_writable, write_state

FILE_FORMAT = 2
FLOAT32_MAX = 3.4028234663852886e38

# The MISSION_ITEM_INT field each integer field is sent in, as (min, max).
_INT_RANGES: dict[str, tuple[int, int]] = {
    "seq": (0, 0xFFFF), "frame": (0, 0xFF), "command": (0, 0xFFFF), "current": (0, 0xFF),
    "autocontinue": (0, 0xFF), "x": (-2**31, 2**31 - 1), "y": (-2**31, 2**31 - 1),
    "mission_type": (0, 0xFF),
}
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
_FIELDS = tuple(f.name for f in fields(MissionItem))
_KEYS = {"format"} | {t.name.lower() for t in MissionType}


class MissionStoreError(ValueError):
    """A mission file, or a list to store, that cannot be accepted; says where."""


@dataclass(frozen=True)
class MissionChange:
    """A checked list and the whole mission file that records it (see `prepare`)."""

    mission_type: MissionType
    items: tuple[MissionItem, ...]
    data: bytes
    version: int


class MissionStore:
    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self._lists: dict[MissionType, list[MissionItem]] = {t: [] for t in MissionType}
        self._version = 0
        self.notices: list[Notice] = []
        if path is not None:
            loaded, self.notices = load_state(path, parse_mission_file, MissionStoreError)
            if loaded is not None:
                self._lists.update(loaded)
            unwritable = probe_writable(path)
            if unwritable:
                self.notices.append(unwritable)

    def get(self, mission_type: MissionType) -> list[MissionItem]:
        return list(self._lists[mission_type])

    def replace(self, mission_type: MissionType, items: list[MissionItem]) -> None:
        """Check, persist, then store; the previous list stays if this raises.

        Raises `MissionStoreError` for a list that would not load back, and
        `StateWriteError` when the file could not be written.
        """
        change = self.prepare(mission_type, items)
        if self.path is not None:
            write_state(self.path, change.data)
        self.commit(change)

    def prepare(self, mission_type: MissionType, items: list[MissionItem]) -> MissionChange:
        """The checked change and its file bytes, touching nothing (for a writer in a worker)."""
        where = f"{self.path or 'mission list'}: {mission_type.name.lower()}"
        rows = [it.to_dict() for it in items]
        for i, row in enumerate(rows):
            _check_loaded_item(row, i, mission_type, where)
        _check_whole_list(items, mission_type, where)
        doc: dict[str, object] = {"format": FILE_FORMAT}
        doc.update({t.name.lower(): rows if t is mission_type
                    else [i.to_dict() for i in self._lists[t]] for t in MissionType})
        data = (json.dumps(doc, indent=1) + "\n").encode()
        return MissionChange(mission_type, tuple(items), data, self._version)

    def commit(self, change: MissionChange) -> None:
        """Store a prepared change once its file is written."""
        if change.version != self._version:
            raise MissionStoreError("change prepared on an older state; prepare again")
        self._lists[change.mission_type] = list(change.items)
        self._version += 1


def parse_mission_file(path: Path, data: bytes) -> dict[MissionType, list[MissionItem]]:
    """The lists a mission file holds; `MissionStoreError` naming the file and what is wrong."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise MissionStoreError(f"{path}:{line}: byte 0x{data[e.start]:02x} is not UTF-8 "
                                "text (a binary file?)") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MissionStoreError(f"{path}:{e.lineno}: not JSON: {e.msg}") from None
    except (ValueError, RecursionError) as e:  # huge integers, deep nesting
        raise MissionStoreError(f"{path}: not readable JSON: {str(e)[:80]}") from None
    if not isinstance(doc, dict):
        raise MissionStoreError(f"{path}: expected a JSON object with keys "
                                f"{', '.join(sorted(_KEYS))}; got {type(doc).__name__}")
    unknown = sorted(str(k) for k in doc if k not in _KEYS)
    if unknown:
        raise MissionStoreError(f"{path}: unknown key {unknown[0][:40]!r} (expected "
                                f"{', '.join(sorted(_KEYS))})")
    if "format" in doc and (type(doc["format"]) is not int or doc["format"] != FILE_FORMAT):
        raise MissionStoreError(f"{path}: unknown format {str(doc['format'])[:20]!r}, "
                                f"expected {FILE_FORMAT}")
    lists: dict[MissionType, list[MissionItem]] = {}
    for t in MissionType:
        raw = doc.get(t.name.lower(), [])
        where = f"{path}: {t.name.lower()}"
        if not isinstance(raw, list):
            raise MissionStoreError(f"{where}: expected a list of items, got "
                                    f"{type(raw).__name__}")
        items = [_check_loaded_item(d, i, t, where) for i, d in enumerate(raw)]
        _check_whole_list(items, t, where)
        lists[t] = items
    return lists


def _check_loaded_item(d: object, index: int, mission_type: MissionType,
                       where: str) -> MissionItem:
    """The item `d` describes, if an upload could have stored it; else `MissionStoreError`."""
    where = f"{where} item {index}"
    if not isinstance(d, dict):
        raise MissionStoreError(f"{where}: expected an object, got {type(d).__name__}")
    missing = [k for k in _FIELDS if k not in d]
    extra = sorted(str(k) for k in d if k not in _FIELDS)
    if missing or extra:
        raise MissionStoreError(f"{where}: " + "; ".join(
            ([f"missing {', '.join(missing)}"] if missing else [])
            + ([f"unknown field {extra[0][:30]!r}"] if extra else [])))
    for k, (lo, hi) in _INT_RANGES.items():
        v = d[k]
        if not isinstance(v, int) or isinstance(v, bool):
            raise MissionStoreError(f"{where}: {k} is {_show(v)}, not an integer")
        if not lo <= v <= hi:
            raise MissionStoreError(f"{where}: {k} = {_show(v)} outside {lo}..{hi}")
    for k in _FLOAT_FIELDS:
        v = d[k]
        if not isinstance(v, int | float) or isinstance(v, bool):
            raise MissionStoreError(f"{where}: {k} is {_show(v)}, not a number")
        if abs(v) > FLOAT32_MAX and not math.isinf(v):  # an int this big is never inf
            raise MissionStoreError(f"{where}: {k} = {_show(v)} does not fit a float32")
    if d["seq"] != index:
        raise MissionStoreError(f"{where}: seq is {d['seq']}, expected {index}")
    if d["mission_type"] != mission_type:
        raise MissionStoreError(f"{where}: mission_type is {d['mission_type']}, "
                                f"expected {int(mission_type)}")
    item = MissionItem(**{k: (float(d[k]) if k in _FLOAT_FIELDS else int(d[k]))
                          for k in _FIELDS})
    try:
        result = check_item(item, mission_type)
    except (ValueError, OverflowError) as e:
        raise MissionStoreError(f"{where}: refused: {e}") from None
    if result is not MissionResult.ACCEPTED:
        raise MissionStoreError(f"{where}: refused as an upload would be: {result.name}")
    return item


def _check_whole_list(items: list[MissionItem], mission_type: MissionType, where: str) -> None:
    try:
        result = check_plan(items, mission_type)
    except (ValueError, OverflowError) as e:  # a jump target of NaN, say
        raise MissionStoreError(f"{where}: refused: {e}") from None
    if result is not MissionResult.ACCEPTED:
        raise MissionStoreError(f"{where}: refused as an upload would be: {result.name}")


def _show(v: object) -> str:
    return repr(v)[:30]
