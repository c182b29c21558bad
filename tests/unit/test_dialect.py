"""The chain-formation dialect as a pymavlink user and QGroundControl see it."""

from __future__ import annotations

import importlib.util
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import all as mav_all
from pymavlink.dialects.v20 import ardupilotmega, common

from mission import chain
from mission.dialect import corral
from mission.dialect.build import MODULE_PATH, XML_PATH, generate_python
from mission.dialect.qgc import JSON_PATH, render

# The ids and names as the issue asks for them, written here by hand (not read back from
# the dialect), so a renumbering or a renamed step fails this test.
EXPECTED = {
    31100: "MAV_CMD_CORRAL_WAIT_FORMATION_START",
    31101: "MAV_CMD_CORRAL_NAV_DOCK",
    31102: "MAV_CMD_CORRAL_NAV_SEPARATE",
    31103: "MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET",
    31104: "MAV_CMD_CORRAL_NAV_CLOSE_RING",
}
USER_RANGE = range(31000, 32000)  # common.xml: "user defined range (31000 to 31999)"


def _xml_commands() -> dict[int, ET.Element]:
    root = ET.parse(XML_PATH).getroot()
    return {int(e.get("value", "")): e
            for e in root.iterfind("./enums/enum[@name='MAV_CMD']/entry")}


def test_ids_sit_in_the_user_range_and_collide_with_no_shipped_dialect() -> None:
    assert set(_xml_commands()) == set(EXPECTED)
    for cmd_id, name in EXPECTED.items():
        assert cmd_id in USER_RANGE
        for other in (common, ardupilotmega, mav_all):
            assert cmd_id not in other.enums["MAV_CMD"], (cmd_id, other.__name__)
            assert not hasattr(other, name), (name, other.__name__)
    # The tests elsewhere use 31999 as "a command nobody knows"; it must stay unknown.
    assert 31999 not in corral.enums["MAV_CMD"]


def test_the_committed_module_is_what_mavgen_builds_today(tmp_path: Path) -> None:
    fresh = generate_python(tmp_path)
    assert fresh.read_bytes() == MODULE_PATH.read_bytes(), \
        "corral.py drifted from corral.xml: run `python -m mission.dialect.build`"


def test_a_pymavlink_user_loading_the_generated_module_sees_the_steps(tmp_path: Path) -> None:
    # Loaded as a stranger would: the module freshly generated, imported from a file path.
    spec = importlib.util.spec_from_file_location("corral_fresh", generate_python(tmp_path))
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for cmd_id, name in EXPECTED.items():
        assert getattr(mod, name) == cmd_id
        entry = mod.enums["MAV_CMD"][cmd_id]
        assert entry.name == name
        for p in _xml_commands()[cmd_id].iterfind("param"):
            index = int(p.get("index", ""))
            assert entry.label[index] == p.get("label")
            assert entry.param[index] == (p.text or "").strip()
    assert mod.enums["MAV_CMD"][31101].has_location
    assert not mod.enums["MAV_CMD"][31100].has_location
    assert mod.CORRAL_APPROACH_SIDE_STERN == 3
    # Everything of common.xml is still there, under the same numbers.
    assert mod.MAV_CMD_NAV_WAYPOINT == common.MAV_CMD_NAV_WAYPOINT
    assert mod.MAVLINK_MSG_ID_MISSION_ITEM_INT == common.MAVLINK_MSG_ID_MISSION_ITEM_INT


def test_a_dock_item_packed_with_the_dialect_decodes_with_the_vehicles_dialect() -> None:
    """No new messages: the items travel in MISSION_ITEM_INT, whose CRC is common's."""
    gcs = corral.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = corral.MAVLink_mission_item_int_message(
        1, 1, 3, corral.MAV_FRAME_GLOBAL_INT, corral.MAV_CMD_CORRAL_NAV_DOCK, 0, 1,
        4, 120, corral.CORRAL_APPROACH_SIDE_STERN, 0, 306190000, -963390000, 0, 0)
    decoded = mav_all.MAVLink(None).parse_char(msg.pack(gcs))
    assert decoded.get_type() == "MISSION_ITEM_INT"
    assert (decoded.command, decoded.param1, decoded.param2, decoded.param3) == (31101, 4, 120, 3)


def test_chain_constants_are_the_dialects() -> None:
    assert chain.NAV_DOCK == 31101 and chain.NAV_CLOSE_RING == 31104
    assert chain.CHAIN_COMMANDS == frozenset(EXPECTED)
    assert chain.CHAIN_NAV_COMMANDS == frozenset(EXPECTED) - {31100}


# QGroundControl's MissionCommandUIInfo::loadJsonInfo refuses any other key (read from
# src/MissionManager/MissionCommandUIInfo.cc).
QGC_TOP_KEYS = {"id", "rawName", "friendlyName", "description", "standaloneCoordinate",
                "specifiesCoordinate", "friendlyEdit", "param1", "param2", "param3", "param4",
                "param5", "param6", "param7", "paramRemove", "category",
                "specifiesAltitudeOnly", "isLandCommand", "isTakeoffCommand",
                "isLoiterCommand", "comment"}
QGC_PARAM_KEYS = {"default", "decimalPlaces", "enumStrings", "enumValues", "label", "units",
                  "nanUnchanged", "min", "max", "comment"}


def test_qgc_metadata_is_current_and_loads_under_qgcs_rules() -> None:
    assert JSON_PATH.read_text(encoding="utf-8") == render(), \
        "docs/qgc-mission-commands.json drifted: run `python -m mission.dialect.qgc`"
    doc = json.loads(JSON_PATH.read_text(encoding="utf-8"))
    assert doc["version"] == 1
    infos = {i["id"]: i for i in doc["mavCmdInfo"]}
    assert {k: v["rawName"] for k, v in infos.items()} == EXPECTED
    for cmd_id, info in infos.items():
        assert set(info) <= QGC_TOP_KEYS
        assert info["friendlyName"] != info["rawName"] and info["description"]  # friendlyEdit
        assert info["specifiesCoordinate"] == (cmd_id != 31100)
        for key in (f"param{i}" for i in range(1, 8)):
            if key not in info:
                continue
            p = info[key]
            assert set(p) <= QGC_PARAM_KEYS and p["label"]
            if p["default"] is None:
                assert p.get("nanUnchanged") is True  # else QGC refuses a null default
            else:
                assert p.get("min", -math.inf) <= p["default"] <= p.get("max", math.inf)
            if "enumStrings" in p:
                assert len(p["enumStrings"].split(",")) == len(p["enumValues"].split(","))
    side = infos[31101]["param3"]
    assert side["enumValues"] == "0,1,2,3" and side["enumStrings"] == "Any,Port,Starboard,Stern"
    assert infos[31102]["param2"]["units"] == "m/s"


def test_a_misspelt_unit_in_the_dialect_fails_the_build(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text(XML_PATH.read_text(encoding="utf-8").replace('units="m/s"', 'units="knots"'),
                   encoding="utf-8")
    with pytest.raises(RuntimeError, match="mavgen failed"):
        generate_python(tmp_path / "out", bad)
