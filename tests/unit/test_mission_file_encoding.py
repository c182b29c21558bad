"""The mission file as the upload path writes it: each item checked and encoded as it
arrives (`MissionStore.check_ahead`), the file assembled at the end (`prepare`).

The truth is the loader's own check (`_check_loaded_item`, what a restart runs) and the
JSON the file holds, read back with `json.loads`.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.items import MissionItem, MissionType
from mission.store import (
    MissionStore,
    MissionStoreError,
    _check_loaded_item,
    _checked_text,
)


def waypoint(seq: int) -> MissionItem:
    return MissionItem(seq, 6, 16, 1 if seq == 0 else 0, 1, 0.0, 0.0, 0.0, math.nan,
                       306190000 + 300 * seq, -963390000, float(seq % 7), 0)


def test_items_checked_ahead_make_the_same_file_that_loads_back(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "missions.json"
    store = MissionStore(path)
    items = [waypoint(i) for i in range(5)]
    for it in items[:3]:  # as an upload does: the last two not yet checked
        store.check_ahead(it, MissionType.MISSION)
    store.replace(MissionType.MISSION, items)
    doc = json.loads(path.read_text())
    assert set(doc) == {"format", "mission", "fence", "rally"}
    assert doc["fence"] == doc["rally"] == []
    for it, row in zip(items, doc["mission"], strict=True):
        assert row["seq"] == it.seq and row["x"] == it.x and row["z"] == it.z
        assert math.isnan(row["param4"])
    again = MissionStore(path).get(MissionType.MISSION)
    assert [i.comparable() for i in again] == [i.comparable() for i in items]
    lines = [ln for ln in path.read_text().splitlines() if ln.startswith("  {")]
    assert [json.loads(ln.rstrip(","))["seq"] for ln in lines] == [0, 1, 2, 3, 4]  # a line each


def test_an_item_other_than_the_one_checked_ahead_is_checked_again() -> None:
    store = MissionStore()
    good = waypoint(1)
    store.check_ahead(good, MissionType.MISSION)
    bad = replace(good, x=2**40)  # same seq, not the object checked: beyond int32
    with pytest.raises(MissionStoreError, match="x = 1099511627776"):
        store.prepare(MissionType.MISSION, [waypoint(0), bad])
    moved = replace(waypoint(2), seq=1)
    store.check_ahead(waypoint(2), MissionType.MISSION)
    store.prepare(MissionType.MISSION, [waypoint(0), moved])  # re-checked at its place


@settings(max_examples=300, derandomize=True, deadline=None)
@given(x=st.one_of(st.integers(-2**33, 2**33), st.floats(allow_nan=True)),
       p1=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5)),
       z=st.floats(allow_nan=True, allow_infinity=True, width=64),
       command=st.sampled_from([16, 17, 19, 20, 177, 178, 179, 5000, 400]),
       frame=st.integers(0, 300), seq=st.integers(0, 3))
def test_the_fast_check_refuses_exactly_what_the_loader_refuses(x, p1, z, command, frame,  # type: ignore[no-untyped-def]
                                                                seq) -> None:
    item = MissionItem(seq, frame, command, 0, 1, p1, 0.0, 0.0, 0.0, x, 0, z, 0)
    try:
        _check_loaded_item(item.to_dict(), seq, MissionType.MISSION, "w")
        loader_ok = True
    except MissionStoreError:
        loader_ok = False
    try:
        _checked_text(item, seq, MissionType.MISSION, "w")
        fast_ok = True
    except MissionStoreError:
        fast_ok = False
    assert fast_ok == loader_ok
