"""GPS_RAW_INT says what the simulated receiver said, through the wire format."""

from __future__ import annotations

import numpy as np

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.telemetry import gps_raw_int_message
from companion.geo import LocalFrame
from sim.sensors import GpsModel, SensorSpec, TrueState


def on_the_wire(msg):  # type: ignore[no-untyped-def]
    return M.MAVLink(None).parse_char(msg.pack(M.MAVLink(None, srcSystem=1, srcComponent=1)))


def test_gps_raw_int_reports_fix_type_satellites_hdop_and_accuracy_as_received() -> None:
    spec = SensorSpec(gps_outage_rate_per_h=120.0, gps_outage_mean_s=10.0,
                      gps_satellites_sigma=3.0)
    gps = GpsModel(spec, LocalFrame(30.6190, -96.3390), np.random.default_rng(2))
    seen_types = set()
    for k in range(4000):
        fix = gps.sample(TrueState((k + 1) / spec.gps_rate_hz, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0),
                                   0.0, 0.0))
        msg = on_the_wire(gps_raw_int_message(fix))
        seen_types.add(msg.fix_type)
        assert msg.fix_type == fix.fix_type and msg.satellites_visible == fix.satellites
        assert msg.time_usec == round(fix.fix_time_s * 1e6)  # the fix's epoch, not arrival
        assert abs(msg.h_acc - fix.eph_m * 1000) <= 0.5
        if fix.fix_type >= M.GPS_FIX_TYPE_2D_FIX:
            assert abs(msg.eph - fix.hdop * 100) <= 0.5
        else:  # no solution: HDOP, speed and course are unknown
            assert msg.eph == msg.vel == msg.cog == 0xFFFF
    assert seen_types == {M.GPS_FIX_TYPE_NO_FIX, M.GPS_FIX_TYPE_2D_FIX, M.GPS_FIX_TYPE_3D_FIX}


def test_gps_raw_int_without_a_receiver_says_no_gps() -> None:
    msg = on_the_wire(gps_raw_int_message(None))
    assert msg.fix_type == M.GPS_FIX_TYPE_NO_GPS and msg.satellites_visible == 255
