"""QGroundControl .plan files: round trips, QGC's layout, and bad files named by field."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot_bridge.dialect import mavlink as M
from mission import chain
from mission.items import MissionItem, MissionType, item
from mission.plan_file import (
    FenceCircle,
    FencePolygon,
    PlanFile,
    PlanFileError,
    RallyPoint,
    fence_around,
    plan_from_json_text,
    read_plan,
    write_plan,
)
from mission.planner import BoatStart, plan_formation
from mission.regions import Region

LAT0, LON0 = 30.6190, -96.3390


def at(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, LAT0, LON0, 0.0)
    return float(lat), float(lon)


def formation() -> dict[int, list[MissionItem]]:
    boats = [BoatStart(i + 1, *at(-40.0, 5.0 * i)) for i in range(4)]
    return plan_formation(Region.from_circle(LAT0, LON0, 6.0), boats, 30.0, 4).missions


def fields(i: MissionItem) -> tuple:
    return (*i.comparable(), i.autocontinue, i.mission_type)


def test_every_boats_mission_round_trips_with_fence_and_rally(tmp_path: Path) -> None:
    fence = (FencePolygon((at(-50, -50), at(-50, 50), at(50, 50), at(50, -50))),
             FenceCircle(LAT0, LON0, 6.0, inclusion=False))
    rally = (RallyPoint(*at(-45.0, 0.0), 0.0),)
    for sysid, items in formation().items():
        path = tmp_path / f"boat{sysid}.plan"
        write_plan(path, items, fence=fence, rally=rally)
        back = read_plan(path)
        assert [fields(i) for i in back.mission] == [fields(i) for i in items]
        assert back.fence == fence and back.rally == rally
        assert back.home_lat_lon_alt == (items[1].x / 1e7, items[1].y / 1e7, 0.0)


def test_the_file_is_laid_out_as_qgroundcontrol_saves_one(tmp_path: Path) -> None:
    items = formation()[1]
    path = tmp_path / "boat.plan"
    write_plan(path, PlanFile(tuple(items), (FenceCircle(LAT0, LON0, 6.0, False),)))
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert (doc["fileType"], doc["version"]) == ("Plan", 1)
    assert doc["mission"]["version"] == doc["geoFence"]["version"] == 2
    assert doc["rallyPoints"] == {"version": 2, "points": []}
    assert len(doc["mission"]["plannedHomePosition"]) == 3
    wp = next(j for j in doc["mission"]["items"] if j["command"] == M.MAV_CMD_NAV_WAYPOINT)
    assert wp["type"] == "SimpleItem" and wp["autoContinue"] is True
    assert wp["params"][3] is None  # NaN yaw: QGC's null
    i = next(i for i in items if i.command == M.MAV_CMD_NAV_WAYPOINT)
    assert wp["params"][4:6] == [i.x / 1e7, i.y / 1e7]
    assert wp["frame"] == M.MAV_FRAME_GLOBAL_INT
    wait = next(j for j in doc["mission"]["items"] if j["command"] == chain.WAIT_FORMATION_START)
    assert wait["frame"] == M.MAV_FRAME_MISSION and wait["params"][4:6] == [0, 0]
    assert doc["geoFence"]["circles"] == [{"version": 1, "inclusion": False,
                                           "circle": {"center": [LAT0, LON0], "radius": 6.0}}]


def test_fence_and_rally_items_are_the_mavlink_lists(tmp_path: Path) -> None:
    plan = PlanFile((), (FencePolygon((at(0, 0), at(0, 9), at(9, 9))),
                         fence_around(Region.from_circle(LAT0, LON0, 6.0))),
                    (RallyPoint(LAT0, LON0, 2.0),))
    fence = plan.fence_items()
    assert [i.command for i in fence] == [M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 3 + [
        M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION]
    assert [i.param1 for i in fence] == [3.0, 3.0, 3.0, 6.0]
    assert all(i.mission_type == MissionType.FENCE for i in fence)
    assert [i.seq for i in fence] == [0, 1, 2, 3]
    (r,) = plan.rally_items()
    assert (r.command, r.x, r.y, r.z) == (M.MAV_CMD_NAV_RALLY_POINT, round(LAT0 * 1e7),
                                          round(LON0 * 1e7), 2.0)


def test_a_plan_that_cannot_be_written_leaves_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "boat.plan"
    good = formation()[2]
    write_plan(path, good)
    before = path.read_bytes()
    bad = [item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, math.inf)]
    with pytest.raises(PlanFileError, match=r"mission.items\[0\].params\[1\]: inf"):
        write_plan(path, bad)
    assert path.read_bytes() == before
    fence_item = item(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 5,
                      mission_type=MissionType.FENCE)
    with pytest.raises(PlanFileError, match="FENCE item in the mission"):
        write_plan(path, [fence_item])


GOOD = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 0, "vehicleType": 11,
                    "plannedHomePosition": [LAT0, LON0, 0],
                    "items": [{"type": "SimpleItem", "command": 16, "frame": 3,
                               "autoContinue": True, "doJumpId": 1,
                               "params": [0, 0, 0, None, LAT0, LON0, 0]}]},
        "geoFence": {"version": 2, "polygons": [], "circles": []},
        "rallyPoints": {"version": 2, "points": []}}


def edited(path: str, value: object) -> str:
    doc = json.loads(json.dumps(GOOD))
    *parents, last = path.split(".")
    node = doc
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    node[int(last) if last.isdigit() else last] = value
    return json.dumps(doc)


def test_a_qgc_file_reads_with_null_as_nan(tmp_path: Path) -> None:
    path = tmp_path / "qgc.plan"
    path.write_text(json.dumps(GOOD), encoding="utf-8")
    (wp,) = read_plan(path).mission
    assert math.isnan(wp.param4) and wp.x == round(LAT0 * 1e7) and wp.frame == 3


@pytest.mark.parametrize(("text", "match"), [
    (b"", "the file is empty"),
    (b"   \n", "the file is empty"),
    (json.dumps(GOOD)[:120].encode(), r"line 1 column \d+: not JSON"),
    (json.dumps(GOOD, indent=1).replace("null", "NaN").encode(),
     r"line \d+: NaN is not JSON \(QGroundControl writes null"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "binary data"),
    ('{\n "fileType": "Plan",\n "groundStation": "Caf\u00e9"\n}'.encode("latin-1"),
     "line 3: byte 0xe9 is not UTF-8"),
    (b"[1, 2]", r"\(top level\): must be an object, not list"),
    (edited("fileType", "Mission").encode(), "fileType: 'Mission'"),
    (edited("version", 2).encode(), "version: 2; this reader knows version 1"),
    (edited("mission", None).encode(), "mission: must be an object, not null"),
    (edited("mission.version", 1).encode(), "mission.version: 1"),
    (edited("mission.items", {}).encode(), "mission.items: must be a list"),
    (edited("mission.items.0.command", "16").encode(),
     r"mission.items\[0\].command: must be a whole number 0..65535, not '16'"),
    (edited("mission.items.0.command", 16.5).encode(), r"mission.items\[0\].command"),
    (edited("mission.items.0.autoContinue", 1).encode(),
     r"mission.items\[0\].autoContinue: must be true or false, not int"),
    (edited("mission.items.0.params", [0, 0, 0]).encode(), r"mission.items\[0\].params: .*7"),
    (edited("mission.items.0.params.1", "2").encode(),
     r"mission.items\[0\].params\[1\]: must be a number, not str"),
    (edited("mission.items.0.params.4", 95.0).encode(),
     r"mission.items\[0\].params\[4\]: latitude 95.0 outside -90..90"),
    (edited("mission.items.0.params.0", 1e999).encode().replace(b"Infinity", b"1e999"),
     r"mission.items\[0\].params\[0\]: inf is not a finite number"),
    (edited("mission.items.0.type", "ComplexItem").encode(), r"mission.items\[0\].type: a Complex"),
    (edited("mission.plannedHomePosition", [1, 2]).encode(), "plannedHomePosition"),
    (edited("geoFence.circles", [{"circle": {"center": [LAT0, LON0], "radius": 0},
                                  "inclusion": True}]).encode(),
     r"geoFence.circles\[0\].circle.radius: must be more than 0"),
    (edited("geoFence.polygons", [{"polygon": [[LAT0, LON0]], "inclusion": True}]).encode(),
     r"geoFence.polygons\[0\].polygon: 1 vertices"),
    (edited("rallyPoints.points", [[LAT0, 200.0, 0]]).encode(),
     r"rallyPoints.points\[0\]\[1\]: 200.0 outside -180..180"),
])
def test_a_bad_file_names_the_line_or_field(tmp_path: Path, text: bytes, match: str) -> None:
    path = tmp_path / "bad.plan"
    path.write_bytes(text)
    with pytest.raises(PlanFileError, match=match) as err:
        read_plan(path)
    assert str(path) in str(err.value)


def test_a_missing_file_says_so(tmp_path: Path) -> None:
    with pytest.raises(PlanFileError, match="cannot read"):
        read_plan(tmp_path / "nowhere.plan")


# Any JSON at all, and any edit of a good file: the reader answers with PlanFileError or a
# PlanFile, never another exception.
_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.just(10**400) | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner,
                                                                 max_size=5),
    max_leaves=20)


@settings(max_examples=100, deadline=None)
@given(doc=_json, where=st.sampled_from(["fileType", "version", "mission", "mission.version",
                                         "mission.items", "mission.items.0",
                                         "mission.items.0.params", "mission.items.0.params.4",
                                         "mission.items.0.frame", "mission.plannedHomePosition",
                                         "geoFence", "geoFence.polygons", "geoFence.circles",
                                         "rallyPoints.points", "mission.items.0.command"]))
def test_no_json_makes_the_reader_fail_any_other_way(doc: object, where: str) -> None:
    for text in (json.dumps(doc), edited(where, doc)):
        try:
            plan_from_json_text(text)
        except PlanFileError:
            pass
