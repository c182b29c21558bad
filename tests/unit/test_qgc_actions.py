"""docs/qgc-mavlink-actions.json: in the shape QGC loads, and every button does what it says.

The keys and types are those QGC's MavlinkActionManager::_loadActionsFile checks
(src/QmlControls/MavlinkActionManager.cc); each action is then sent, as QGC sends
it (COMMAND_LONG, unset params 0), to a boat with a mission, and must be accepted
and leave the boat in the mode it names.
"""

from __future__ import annotations

import json
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.modes import MODE_NAMES
from companion.modes import Mode
from mission.items import MissionType
from tests.sitl.missions import lawnmower
from tests.unit.vehicle_harness import VehicleHarness, of_type

ACTIONS = Path(__file__).resolve().parents[2] / "docs" / "qgc-mavlink-actions.json"
REQUIRED = {"label": str, "description": str, "mavCmd": int}
OPTIONAL = {"compId", *(f"param{i}" for i in range(1, 8))}


def load() -> list[dict]:
    doc = json.loads(ACTIONS.read_text())
    assert doc["fileType"] == "MavlinkActions" and doc["version"] == 1
    return doc["actions"]


def test_actions_file_has_only_the_keys_qgc_reads() -> None:
    for action in load():
        for key, kind in REQUIRED.items():
            assert isinstance(action[key], kind), (action, key)
        assert set(action) <= set(REQUIRED) | OPTIONAL, action
        assert all(isinstance(action[k], int | float) for k in set(action) & OPTIONAL)


def test_every_action_is_accepted_and_sets_the_mode_it_names() -> None:
    # DOCK needs a partner: the dock command (USER_1) enters it, not a mode button.
    expected = {f"Mode: {name}": mode for mode, name in MODE_NAMES.items()
                if mode is not Mode.DOCK}
    expected |= {"Start mission": Mode.AUTO, "Return to launch": Mode.RTL,
                 "Standard mode: Mission": Mode.AUTO, "Standard mode: Safe recovery": Mode.RTL}
    actions = load()
    assert {a["label"] for a in actions} == set(expected)
    with VehicleHarness() as h:
        h.autopilot.missions.replace(MissionType.MISSION, lawnmower(4))
        h.autopilot.mission_replaced(MissionType.MISSION)
        h.run(3.0)
        assert h.autopilot.arm().accepted
        for action in actions:
            params = [float(action.get(f"param{i}", 0.0)) for i in range(1, 8)]
            out = h.deliver(M.MAVLink_command_long_message(1, action.get("compId", 1),
                                                           action["mavCmd"], 0, *params))
            assert [a.result for a in of_type(out, "COMMAND_ACK")] == \
                [M.MAV_RESULT_ACCEPTED], action["label"]
            assert h.autopilot.mode is expected[action["label"]], action["label"]
            h.run(0.5)
