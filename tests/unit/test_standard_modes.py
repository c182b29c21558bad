"""Standard modes against the MAVLink spec's own rules, and the landed state a GCS sees.

The rules are read from the spec's MAV_STANDARD_MODE descriptions as pymavlink ships
them (development.xml), so a test fails if we advertise a mode the spec keeps from
a boat, or if a mode does not do what its description says, judged by the
simulator's ground truth.
"""

from __future__ import annotations

import math

import pytest

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.modes import MODE_NAMES, base_mode_flags
from companion.modes import Mode
from mission.items import MissionType
from tests.sitl.missions import FRAME, lawnmower
from tests.unit.vehicle_harness import VehicleHarness, of_type

SPEC = M.enums["MAV_STANDARD_MODE"]
STANDARD = [v for v in SPEC if v not in (M.MAV_STANDARD_MODE_NON_STANDARD,
                                         M.MAV_STANDARD_MODE_ENUM_END)]
BOATS_EXCLUDED = "Other vehicle types must not support this mode"


def command_long(command: int, *params: float) -> object:
    p = [*params, *[0.0] * (7 - len(params))]
    return M.MAVLink_command_long_message(1, 1, command, 0, *p)


def kind_of(standard_mode: int) -> str:
    """'manual' or 'auto', from the description's first line, e.g. 'Mission mode (automatic).'"""
    first = SPEC[standard_mode].description.strip().splitlines()[0]
    return "manual" if "(manual)" in first else "auto"


def advertised(h: VehicleHarness) -> list:
    """AVAILABLE_MODES asked one index at a time, as QGC 4.4 asks."""
    first = of_type(h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                           M.MAVLINK_MSG_ID_AVAILABLE_MODES, 1)),
                    "AVAILABLE_MODES")
    modes = list(first)
    for index in range(2, first[0].number_modes + 1):
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_AVAILABLE_MODES, index))
        modes += of_type(out, "AVAILABLE_MODES")
    return modes


def test_modes_are_listed_one_index_at_a_time_with_the_names_qgc_shows() -> None:
    with VehicleHarness() as h:
        modes = advertised(h)
    assert [m.mode_index for m in modes] == list(range(1, len(Mode) + 1))
    assert [(m.custom_mode, m.mode_name) for m in modes] == [
        (0, "Manual"), (4, "Hold"), (5, "Loiter"), (8, "Dock"), (10, "Auto"), (11, "RTL"),
            (15, "Guided")]
    assert set(MODE_NAMES.values()) == {m.mode_name for m in modes}


def test_no_mode_the_spec_keeps_from_a_boat_is_advertised_or_accepted() -> None:
    forbidden = [s for s in STANDARD if BOATS_EXCLUDED in SPEC[s].description]
    # The spec's text today: POSITION_HOLD, ORBIT, CRUISE, ALTITUDE_HOLD.
    assert M.MAV_STANDARD_MODE_POSITION_HOLD in forbidden
    with VehicleHarness() as h:
        used = {m.standard_mode for m in advertised(h)}
        for s in [*forbidden, M.MAV_STANDARD_MODE_LAND, M.MAV_STANDARD_MODE_TAKEOFF]:
            assert s not in used, SPEC[s].name
            out = h.deliver(command_long(M.MAV_CMD_DO_SET_STANDARD_MODE, s))
            assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_DENIED]


def test_each_advertised_standard_mode_is_of_the_spec_s_kind() -> None:
    """A mode the spec calls automatic sets the AUTO flag; a manual one MANUAL_INPUT."""
    with VehicleHarness() as h:
        modes = advertised(h)
    standard = {m.standard_mode: Mode(m.custom_mode) for m in modes
                if m.standard_mode != M.MAV_STANDARD_MODE_NON_STANDARD}
    assert standard == {M.MAV_STANDARD_MODE_MISSION: Mode.AUTO,
                        M.MAV_STANDARD_MODE_SAFE_RECOVERY: Mode.RTL}
    for s, mode in standard.items():
        flags = base_mode_flags(mode, armed=True)
        if kind_of(s) == "auto":
            assert flags & M.MAV_MODE_FLAG_AUTO_ENABLED, SPEC[s].name
            assert not flags & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        else:
            assert flags & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, SPEC[s].name


def ready(h: VehicleHarness) -> None:
    h.run(3.0)  # a GPS fix and home
    assert h.autopilot.arm().accepted


def test_mission_mode_runs_the_mission_from_the_current_waypoint() -> None:
    assert "executed from the current waypoint" in SPEC[M.MAV_STANDARD_MODE_MISSION].description
    with VehicleHarness() as h:
        ap = h.autopilot
        plan = lawnmower(6)
        ap.missions.replace(MissionType.MISSION, plan)
        ap.mission_replaced(MissionType.MISSION)
        ready(h)
        assert ap.set_current_item(3).accepted
        out = h.deliver(command_long(M.MAV_CMD_DO_SET_STANDARD_MODE,
                                     M.MAV_STANDARD_MODE_MISSION))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_ACCEPTED]
        target = FRAME.to_ne_m(plan[3].x / 1e7, plan[3].y / 1e7)
        before = math.dist(target, h.world.boats[0].north_east_m)
        h.run(8.0)
        assert ap.executor.current >= 3
        assert math.dist(target, h.world.boats[0].north_east_m) < before - 3.0


def test_safe_recovery_takes_the_boat_back_to_home() -> None:
    assert "predefined safe location" in SPEC[M.MAV_STANDARD_MODE_SAFE_RECOVERY].description
    with VehicleHarness() as h:
        ready(h)
        home_lat, home_lon = FRAME.to_lat_lon(15.0, 0.0)
        assert h.autopilot.set_home(home_lat, home_lon).accepted
        out = h.deliver(command_long(M.MAV_CMD_DO_SET_STANDARD_MODE,
                                     M.MAV_STANDARD_MODE_SAFE_RECOVERY))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_ACCEPTED]
        h.run(25.0)
        assert math.dist((15.0, 0.0), h.world.boats[0].north_east_m) < 4.0


@pytest.mark.parametrize("mode", [Mode.MANUAL, Mode.HOLD, Mode.LOITER, Mode.GUIDED])
def test_a_mode_without_a_standard_counterpart_reports_non_standard(mode: Mode) -> None:
    with VehicleHarness() as h:
        ready(h)
        assert h.autopilot.set_mode(mode).accepted
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_CURRENT_MODE))
        [current] = of_type(out, "CURRENT_MODE")
        assert (current.standard_mode, current.custom_mode) == \
            (M.MAV_STANDARD_MODE_NON_STANDARD, mode)


def landed(h: VehicleHarness) -> int:
    out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                 M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE))
    [state] = of_type(out, "EXTENDED_SYS_STATE")
    return state.landed_state


def test_generic_boat_is_under_way_while_armed_in_every_mode() -> None:
    with VehicleHarness() as h:
        h.run(3.0)
        assert landed(h) == M.MAV_LANDED_STATE_ON_GROUND
        assert h.autopilot.arm().accepted
        for mode in (Mode.HOLD, Mode.LOITER, Mode.GUIDED, Mode.RTL, Mode.MANUAL):
            assert h.autopilot.set_mode(mode).accepted
            assert landed(h) == M.MAV_LANDED_STATE_IN_AIR, mode
        assert h.autopilot.disarm().accepted
        assert landed(h) == M.MAV_LANDED_STATE_ON_GROUND


def test_ardupilot_boat_reports_landed_state_undefined_as_rover_does() -> None:
    with VehicleHarness(autopilot=M.MAV_AUTOPILOT_ARDUPILOTMEGA) as h:
        h.run(3.0)
        assert landed(h) == M.MAV_LANDED_STATE_UNDEFINED
        assert h.autopilot.arm().accepted
        assert landed(h) == M.MAV_LANDED_STATE_UNDEFINED
