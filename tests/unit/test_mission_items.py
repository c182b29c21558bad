"""Mission item checks: whatever passes them, the executor can run without raising."""

from __future__ import annotations

import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot_bridge.dialect import mavlink as M
from companion.limits import SPEED_MAX_M_S
from companion.mission_executor import MissionExecutor
from mission.items import MissionResult, MissionType, check_item, check_plan, item

GLOBAL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
LAT, LON = 306190000, -963390000
HOME = (30.619, -96.339)
EXAMPLES = int(os.environ.get("CORRAL_FUZZ_EXAMPLES", "200"))


def wp(seq: int) -> object:
    return item(seq, GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=LAT + seq, y=LON)


def jump(seq: int, target: float, repeats: float) -> object:
    return item(seq, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP, target, repeats)


def check(i: object) -> MissionResult:
    return check_item(i, MissionType.MISSION)  # type: ignore[arg-type]


@pytest.mark.parametrize("target, repeats, result", [
    (0, math.nan, MissionResult.INVALID_PARAM2),
    (math.nan, 1, MissionResult.INVALID_PARAM1),
    (0, math.inf, MissionResult.INVALID_PARAM2),
    (1.5, 1, MissionResult.INVALID_PARAM1),
    (0, 0.5, MissionResult.INVALID_PARAM2),
    (-1, 1, MissionResult.INVALID_PARAM1),
    (0, -2, MissionResult.INVALID_PARAM2),
    (0, -1, MissionResult.ACCEPTED),
    (0, 3, MissionResult.ACCEPTED),
])
def test_jump_needs_a_whole_item_number_and_repeat_count(target: float, repeats: float,
                                                         result: MissionResult) -> None:
    assert check(jump(1, target, repeats)) is result


def test_plan_with_a_nan_jump_target_is_refused_not_raised() -> None:
    plan = [wp(0), jump(1, math.nan, 1)]
    assert check_plan(plan, MissionType.MISSION) is MissionResult.INVALID_PARAM1  # type: ignore[arg-type]


def test_a_loop_of_do_items_only_is_refused() -> None:
    plan = [wp(0), item(1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1),
            jump(2, 1, -1)]
    assert check_plan(plan, MissionType.MISSION) is MissionResult.INVALID_PARAM1  # type: ignore[arg-type]
    assert check_plan([wp(0), jump(1, 0, -1)], MissionType.MISSION) is MissionResult.ACCEPTED  # type: ignore[arg-type]


@pytest.mark.parametrize("speed_m_s, result", [
    (SPEED_MAX_M_S, MissionResult.ACCEPTED),
    (-1.0, MissionResult.ACCEPTED),
    (SPEED_MAX_M_S + 0.5, MissionResult.INVALID_PARAM2),  # 5 m/s was accepted before
    (0.0, MissionResult.INVALID_PARAM2),
    (-2.0, MissionResult.INVALID_PARAM2),
    (math.nan, MissionResult.INVALID_PARAM2),
])
def test_change_speed_item_is_checked_like_the_command(speed_m_s: float,
                                                       result: MissionResult) -> None:
    assert check(item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s)) is result


@pytest.mark.parametrize("frame, p1, x, y, result", [
    (GLOBAL, 0, LAT, LON, MissionResult.ACCEPTED),
    (M.MAV_FRAME_MISSION, 1, 0, 0, MissionResult.ACCEPTED),
    (GLOBAL, 0, 95 * 10**7, LON, MissionResult.INVALID_PARAM5_X),
    (GLOBAL, 0, LAT, -190 * 10**7, MissionResult.INVALID_PARAM6_Y),
    (M.MAV_FRAME_MISSION, 0, LAT, LON, MissionResult.UNSUPPORTED_FRAME),
    (GLOBAL, math.nan, LAT, LON, MissionResult.INVALID_PARAM1),
    (GLOBAL, 2, LAT, LON, MissionResult.INVALID_PARAM1),
])
def test_set_home_item_is_checked_like_the_command(frame: int, p1: float, x: int, y: int,
                                                   result: MissionResult) -> None:
    assert check(item(0, frame, M.MAV_CMD_DO_SET_HOME, p1, x=x, y=y)) is result


@pytest.mark.parametrize("x, y, result", [
    ("306190000", LON, MissionResult.INVALID_PARAM5_X),  # e.g. from a hand-edited file
    (LAT, math.nan, MissionResult.INVALID_PARAM6_Y),
    (LAT, 2**31, MissionResult.INVALID_PARAM6_Y),
    (True, LON, MissionResult.INVALID_PARAM5_X),
])
def test_positions_must_be_int32(x: object, y: object, result: MissionResult) -> None:
    assert check(item(0, GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=x, y=y)) is result  # type: ignore[arg-type]


def test_result_numbers_are_pymavlinks() -> None:
    assert MissionResult.INVALID_PARAM1 == M.MAV_MISSION_INVALID_PARAM1
    assert MissionResult.OPERATION_CANCELLED == M.MAV_MISSION_OPERATION_CANCELLED
    assert MissionType.RALLY == M.MAV_MISSION_TYPE_RALLY


# ------------------------------------------------------------------ property
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=32)
COMMANDS = st.sampled_from([M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_UNLIM,
                            M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                            M.MAV_CMD_DO_JUMP, M.MAV_CMD_DO_CHANGE_SPEED,
                            M.MAV_CMD_DO_SET_HOME, M.MAV_CMD_NAV_LAND])
SMALL = st.one_of(st.sampled_from([-2.0, -1.0, 0.0, 1.0, 2.0, math.nan]), ANY_FLOAT)
INT32 = st.integers(-(2**31), 2**31 - 1)


@st.composite
def any_item(draw: st.DrawFn, seq: int) -> object:
    frame = draw(st.sampled_from([GLOBAL, M.MAV_FRAME_MISSION, M.MAV_FRAME_GLOBAL, 1, 99]))
    return item(seq, frame, draw(COMMANDS),
                draw(SMALL), draw(SMALL), draw(ANY_FLOAT), draw(ANY_FLOAT),
                draw(st.sampled_from([LAT, 0]) | INT32), draw(st.sampled_from([LON, 0]) | INT32),
                draw(ANY_FLOAT))


@st.composite
def plans(draw: st.DrawFn) -> list:
    """A way-point to start from (so the executor gets going), then anything."""
    n = draw(st.integers(1, 5))
    return [wp(0)] + [draw(any_item(seq)) for seq in range(1, n + 1)]


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize="CORRAL_FUZZ_EXAMPLES" not in os.environ, database=None)
@given(plans())
def test_whatever_the_checks_accept_the_executor_runs(plan: list) -> None:
    """The executor is the independent judge: it is what crashed on a NaN jump."""
    accepted = (all(check(i) is MissionResult.ACCEPTED for i in plan)
                and check_plan(plan, MissionType.MISSION) is MissionResult.ACCEPTED)
    if not accepted:
        return
    ex = MissionExecutor(plan)
    lat, lon = HOME
    for t in range(0, 40):
        target, _ = ex.step(float(t), lat, lon, HOME, 2.0)
        if target is not None:
            assert math.isfinite(target.lat_deg) and math.isfinite(target.lon_deg)
            assert math.isfinite(target.radius_m)
            lat, lon = target.lat_deg, target.lon_deg  # arrive at once: exercise every item
