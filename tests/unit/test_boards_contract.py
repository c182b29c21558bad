"""The boards contract, written once, run over every implementation of `Boards`.

Over the simulator's in-process boards and over the CAN boards (DroneCAN on a python-can
virtual bus, the simulator's boards as the nodes). Judged against the simulator's truth.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from tests.unit.boards_rigs import CanRig, SimRig, run


@pytest.fixture(params=[SimRig, CanRig], ids=["sim", "can"])
def rig(request: pytest.FixtureRequest) -> Iterator[SimRig | CanRig]:
    r = request.param()
    yield r
    r.close()


def test_readings_arrive_at_the_boards_rates(rig: SimRig | CanRig) -> None:
    frames = run(rig, 2.0)
    spec = rig.boat.sensor_spec
    count = {name: sum(len(getattr(f, name)) for f in frames)
             for name in ("gps", "compass", "imu", "battery")}
    assert count["gps"] == pytest.approx(2.0 * spec.gps_rate_hz, abs=1)
    assert count["compass"] == pytest.approx(2.0 * spec.compass_rate_hz, abs=1)
    assert count["imu"] == pytest.approx(2.0 * spec.imu_rate_hz, abs=1)
    assert count["battery"] == pytest.approx(2.0, abs=1)
    times = [r.time_s for f in frames for r in f.imu]
    assert times == sorted(times) and 0.0 < times[0] and times[-1] <= 2.0 + 1e-9


def test_a_read_with_nothing_new_is_empty(rig: SimRig | CanRig) -> None:
    run(rig, 0.5)
    again = rig.boards.read()
    assert not (again.gps or again.compass or again.imu or again.battery)


def test_fix_heading_and_gravity_describe_the_boat(rig: SimRig | CanRig) -> None:
    frames = run(rig, 3.0)
    fix = [g for f in frames for g in f.gps][-1]
    north, east = rig.world.frame.to_ne_m(fix.lat_deg, fix.lon_deg)
    true_n, true_e = rig.boat.north_east_m
    assert math.hypot(north - true_n, east - true_e) < 4.0 * fix.eph_m  # the receiver's own σ
    assert fix.fix_type == 3 and fix.satellites >= 4
    heading = [c for f in frames for c in f.compass][-1].heading_rad
    err = (heading - rig.boat.hull.heading_rad + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < math.radians(5)
    imu = [s for f in frames for s in f.imu]
    mean_az = sum(s.accel_m_s2[2] for s in imu) / len(imu)
    assert mean_az == pytest.approx(-9.81, abs=0.2)  # z down: a boat at rest feels −g


def test_full_ahead_on_both_drives_the_boat_forward(rig: SimRig | CanRig) -> None:
    run(rig, 5.0, 1.0, 1.0)
    north, east = rig.boat.north_east_m
    assert north > 2.0 and abs(east) < 0.5 * north  # heading north at the start
    assert rig.boat.hull.command == pytest.approx((1.0, 1.0), abs=1e-3)


def test_left_ahead_right_astern_turns_to_starboard(rig: SimRig | CanRig) -> None:
    run(rig, 2.0, 0.6, -0.6)
    assert rig.boat.hull.yaw_rate_rad_s > 0.05  # clockwise seen from above


def test_demands_beyond_full_scale_are_clamped(rig: SimRig | CanRig) -> None:
    run(rig, 0.1, 5.0, -7.0)
    rig.step()
    assert rig.boat.hull.command == pytest.approx((1.0, -1.0), abs=1e-3)
