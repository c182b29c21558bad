"""Telemetry streams on the wire: each at its interval, and a new interval at once."""

from __future__ import annotations

from autopilot_bridge.dialect import mavlink as M
from tests.unit.vehicle_harness import VehicleHarness, of_type


def set_interval(msg_id: int, interval_us: float) -> object:
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                          msg_id, interval_us, 0, 0, 0, 0, 0)


def test_each_stream_goes_out_at_its_interval() -> None:
    with VehicleHarness() as h:
        msgs: list = []
        for _ in range(100):  # one second of link time in 10 ms updates
            h.clock.advance(0.01)
            h.vehicle.update()
            msgs += h.received()
        # ATTITUDE every 0.1 s, HEARTBEAT every 1 s (the first of each at the first update)
        assert len(of_type(msgs, "ATTITUDE")) == 10
        assert len(of_type(msgs, "HEARTBEAT")) == 1


def test_a_stream_asked_for_between_updates_goes_out_at_the_next_one() -> None:
    with VehicleHarness() as h:
        h.vehicle.update()
        h.received()
        # Every default stream is now next due at 0.1 s or later; this one is due at once.
        sent = h.deliver(set_interval(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 1e6), dt_s=0.01)
        assert len(of_type(sent, "AUTOPILOT_VERSION")) == 1
        assert of_type(sent, "ATTITUDE") == []  # and nothing else early
        # and again at its interval, not before
        msgs: list = []
        for _ in range(100):
            h.clock.advance(0.01)
            h.vehicle.update()
            msgs += h.received()
        assert len(of_type(msgs, "AUTOPILOT_VERSION")) == 1
