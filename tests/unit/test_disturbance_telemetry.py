"""The disturbance estimate and the IMU filter's health on the wire, as a GCS parses them."""

from __future__ import annotations

from autopilot_bridge.dialect import mavlink as M
from companion.boards import ImuSample
from tests.unit.vehicle_harness import VehicleHarness, of_type


def _fly(h: VehicleHarness, seconds: float) -> list:
    msgs: list = []
    for _ in range(round(seconds / 0.01)):
        h.world.step()
        h.autopilot.step()
        h.clock.advance(0.01)
        h.vehicle.update()
        msgs += h.received()
    return msgs


def test_gcs_sees_disturbance_and_filter_health_as_named_values() -> None:
    with VehicleHarness() as h:
        _fly(h, 4.0)  # Eq. 4's samples at rest: the filter has started
        msgs = _fly(h, 1.0)
        values = {m.name: m.value for m in of_type(msgs, "NAMED_VALUE_FLOAT")}
        assert set(values) == {"DIST_X", "DIST_Y", "DIST_HLTH"}
        assert values["DIST_HLTH"] == 0.0  # healthy
        assert all(abs(values[k]) < 2.0 for k in ("DIST_X", "DIST_Y"))


def test_sys_status_reports_a_saturated_accelerometer() -> None:
    with VehicleHarness() as h:
        _fly(h, 4.0)
        status = of_type(_fly(h, 1.0), "SYS_STATUS")[-1]
        assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        now = h.world.time_s
        h.autopilot.disturbance.imu(ImuSample(now, (30.0, 0.0, -9.8), (0.0, 0.0, 0.0)),
                                    (0.0, 0.0), 0.0)  # a reading beyond a 2 g part's range
        msgs = _fly(h, 1.0)
        status = of_type(msgs, "SYS_STATUS")[-1]
        assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        assert 3.0 in [m.value for m in of_type(msgs, "NAMED_VALUE_FLOAT")
                       if m.name == "DIST_HLTH"]
