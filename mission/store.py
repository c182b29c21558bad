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
MAX_AHEAD = 1000  # items `check_ahead` keeps: one upload of the longest list

# The MISSION_ITEM_INT field each integer field is sent in, as (min, max).
_INT_RANGES: dict[str, tuple[int, int]] = {
    "seq": (0, 0xFFFF), "frame": (0, 0xFF), "command": (0, 0xFFFF), "current": (0, 0xFF),
    "autocontinue": (0, 0xFF), "x": (-2**31, 2**31 - 1), "y": (-2**31, 2**31 - 1),
    "mission_type": (0, 0xFF),
}
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
_FIELDS = tuple(f.name for f in fields(MissionItem))
_FIELD_SET = frozenset(_FIELDS)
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
        self._ahead: dict[MissionItem, tuple[MissionItem, MissionType, str]] = {}
        """Items `check_ahead` has checked and encoded, for the next `prepare`."""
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

    def check_ahead(self, item: MissionItem, mission_type: MissionType,
                    accepted: bool = False) -> None:
        """Check and encode one item of an upload under way, while the GCS sends the next.

        `prepare` checks every item of the list as the loader would; done item by item
        here, that work leaves the moment between the last item and its ACK. `accepted`:
        the caller has just had `check_item` accept this very item (it is not run twice).
        Raises `MissionStoreError` as `prepare` would.
        """
        text = _checked_text(item, item.seq, mission_type,
                             f"{self.path or 'mission list'}: {mission_type.name.lower()}",
                             accepted)
        if len(self._ahead) >= MAX_AHEAD:
            self._ahead.clear()
        self._ahead[item] = (item, mission_type, text)

    def prepare(self, mission_type: MissionType, items: list[MissionItem]) -> MissionChange:
        """The checked change and its file bytes, touching nothing (for a writer in a worker)."""
        where = f"{self.path or 'mission list'}: {mission_type.name.lower()}"
        rows = []
        for i, it in enumerate(items):
            ahead = self._ahead.get(it)
            if ahead is not None and ahead[0] is it and ahead[1] is mission_type \
                    and it.seq == i:
                rows.append(ahead[2])  # this very item, checked at this place already
                continue
            rows.append(_checked_text(it, i, mission_type, where))
        self._ahead.clear()
        _check_whole_list(items, mission_type, where)
        lists = {t: rows if t is mission_type
                 else [json.dumps(i.to_dict()) for i in self._lists[t]] for t in MissionType}
        return MissionChange(mission_type, tuple(items), mission_file_bytes(lists),
                             self._version)

    def commit(self, change: MissionChange) -> None:
        """Store a prepared change once its file is written."""
        if change.version != self._version:
            raise MissionStoreError("change prepared on an older state; prepare again")
        self._lists[change.mission_type] = list(change.items)
        self._version += 1


def mission_file_bytes(lists: dict[MissionType, list[str]]) -> bytes:
    """The file for `lists` of JSON-encoded items: one item a line, each encoded by the C
    JSON encoder.

    `json.dumps(indent=...)` falls back to the pure-Python encoder, which took 8 ms of a
    100-item upload's 25 ms; the file reads the same either way.
    """
    parts = [f'{{"format": {FILE_FORMAT}']
    for t in MissionType:
        rows = lists.get(t, [])
        body = ",\n  ".join(rows)
        parts.append(f'"{t.name.lower()}": [' + (f"\n  {body}\n" if rows else "") + "]")
    return (",\n".join(parts) + "}\n").encode()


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
    if d.keys() != _FIELD_SET:
        missing = [k for k in _FIELDS if k not in d]
        extra = sorted(str(k) for k in d if k not in _FIELDS)
        raise MissionStoreError(f"{where}: " + "; ".join(
            ([f"missing {', '.join(missing)}"] if missing else [])
            + ([f"unknown field {extra[0][:30]!r}"] if extra else [])))
    for k, (lo, hi) in _INT_RANGES.items():
        v = d[k]
        if type(v) is not int and (not isinstance(v, int) or isinstance(v, bool)):
            raise MissionStoreError(f"{where}: {k} is {_show(v)}, not an integer")
        if not lo <= v <= hi:
            raise MissionStoreError(f"{where}: {k} = {_show(v)} outside {lo}..{hi}")
    for k in _FLOAT_FIELDS:
        v = d[k]
        if type(v) is not float and (not isinstance(v, (int, float)) or isinstance(v, bool)):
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


def _checked_text(item: MissionItem, index: int, mission_type: MissionType,
                  where: str, accepted: bool = False) -> str:
    """`item` as one line of the file, if the loader would take it back; else
    `MissionStoreError`. What `_check_loaded_item` does, read straight off the item
    when every field already has its exact type (20 µs down to 8 µs an item)."""
    d = item.to_dict()
    if not (all(type(d[k]) is int and lo <= d[k] <= hi for k, (lo, hi) in _INT_RANGES.items())
            and all(type(d[k]) is float and (not abs(d[k]) > FLOAT32_MAX or math.isinf(d[k]))
                    for k in _FLOAT_FIELDS)
            and item.seq == index and item.mission_type == mission_type
            and (accepted or check_item(item, mission_type) is MissionResult.ACCEPTED)):
        _check_loaded_item(d, index, mission_type, where)  # raises, saying what is wrong
    return json.dumps(d)


def _check_whole_list(items: list[MissionItem], mission_type: MissionType, where: str) -> None:
    try:
        result = check_plan(items, mission_type)
    except (ValueError, OverflowError) as e:  # a jump target of NaN, say
        raise MissionStoreError(f"{where}: refused: {e}") from None
    if result is not MissionResult.ACCEPTED:
        raise MissionStoreError(f"{where}: refused as an upload would be: {result.name}")


def _show(v: object) -> str:
    return repr(v)[:30]
