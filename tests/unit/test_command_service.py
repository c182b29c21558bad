"""COMMAND_LONG / COMMAND_INT: exactly one COMMAND_ACK for every command, whatever it carries."""

from __future__ import annotations

import math

import pytest

from autopilot_bridge.command_service import CommandService
from autopilot_bridge.dialect import mavlink as M
from companion.limits import SPEED_MAX_M_S
from companion.modes import Mode
from tests.unit.vehicle_harness import VehicleHarness, of_type


def command_long(command: int, *params: float, target: int = 1) -> object:
    p = [*params, *[0.0] * (7 - len(params))]
    return M.MAVLink_command_long_message(target, 1, command, 0, *p)


def test_request_available_modes_with_infinite_index_is_denied_once() -> None:
    with VehicleHarness() as h:
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_AVAILABLE_MODES, math.inf))
        acks = of_type(out, "COMMAND_ACK")
        assert [(a.command, a.result) for a in acks] == [
            (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_RESULT_DENIED)]
        assert of_type(out, "AVAILABLE_MODES") == []
        assert any("param2" in t.text for t in of_type(out, "STATUSTEXT"))


def test_request_available_modes_by_index_still_answers() -> None:
    with VehicleHarness() as h:
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_AVAILABLE_MODES, 1))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_ACCEPTED]
        assert [m.mode_index for m in of_type(out, "AVAILABLE_MODES")] == [1]


def test_broadcast_command_is_acted_on_and_acked_like_px4_and_ardupilot() -> None:
    with VehicleHarness() as h:
        out = h.deliver(command_long(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5, -1, target=0))
        acks = of_type(out, "COMMAND_ACK")
        assert [(a.result, a.target_system) for a in acks] == [(M.MAV_RESULT_ACCEPTED, 255)]
        assert h.autopilot.cruise_speed_m_s == 1.5


def test_command_for_another_boat_is_left_alone() -> None:
    with VehicleHarness() as h:
        out = h.deliver(command_long(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5, -1, target=2))
        assert of_type(out, "COMMAND_ACK") == []


@pytest.mark.parametrize("speed_m_s", [SPEED_MAX_M_S + 0.1, 0.01, math.nan, math.inf])
def test_change_speed_outside_the_one_limit_is_denied(speed_m_s: float) -> None:
    with VehicleHarness() as h:
        before = h.autopilot.cruise_speed_m_s
        out = h.deliver(command_long(M.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_DENIED]
        assert h.autopilot.cruise_speed_m_s == before


def test_set_home_with_a_use_current_flag_other_than_0_or_1_is_denied() -> None:
    with VehicleHarness() as h:
        out = h.deliver(command_long(M.MAV_CMD_DO_SET_HOME, 2, 0, 0, 0, 30.0, -96.0))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_DENIED]
        assert h.autopilot.home is None


def test_a_handler_that_raises_still_gets_one_failed_ack_and_is_counted() -> None:
    """A bug anywhere below a handler (here: the message provider) costs one FAILED ACK."""
    with VehicleHarness() as h:
        sent: list = []
        texts: list[str] = []

        def broken_provider(msg_id: int, cmd: object) -> None:
            raise ZeroDivisionError("a bug")

        service = CommandService(h.autopilot, 1, 1, False, sent.append,
                                 lambda sev, text: texts.append(text), lambda i, us: True,
                                 broken_provider)  # type: ignore[arg-type]
        assert service.handle(h.frame(command_long(M.MAV_CMD_REQUEST_MESSAGE, 33)), 0.0)
        assert [(m.get_type(), m.result) for m in sent] == [
            ("COMMAND_ACK", M.MAV_RESULT_FAILED)]
        assert service.handler_errors == 1
        assert texts and "ZeroDivisionError" in texts[0]


def test_a_message_sender_that_raises_after_the_ack_does_not_escape() -> None:
    with VehicleHarness() as h:
        sent: list = []

        def provider(msg_id: int, cmd: object):  # type: ignore[no-untyped-def]
            return lambda: 1 / 0

        service = CommandService(h.autopilot, 1, 1, False, sent.append, lambda s, t: None,
                                 lambda i, us: True, provider)
        service.handle(h.frame(command_long(M.MAV_CMD_REQUEST_MESSAGE, 33)), 0.0)
        assert [m.result for m in sent] == [M.MAV_RESULT_ACCEPTED]
        assert service.handler_errors == 1


def test_manual_control_axis_marked_unused_does_not_mean_full_ahead() -> None:
    """INT16_MAX marks an axis unused (MAVLink spec): it must not read as full ahead."""
    for x, r, moves in ((32767, 32767, False), (500, 0, True)):
        with VehicleHarness() as h:
            ap = h.autopilot
            assert ap.set_mode(Mode.MANUAL).accepted and ap.arm(force=True).accepted
            for _ in range(20):
                h.deliver(M.MAVLink_manual_control_message(1, x, 0, 500, r, 0))
                h.world.step()
                ap.step()
            assert (ap.thrust != (0.0, 0.0)) is moves, (x, r, ap.thrust)
