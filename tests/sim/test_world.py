from __future__ import annotations

import math

import numpy as np

from sim.environment import EnvironmentSpec
from sim.hydrodynamics import HullSpec
from sim.world import SimBoards, World, WorldSpec


def run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / world.spec.dt_s)):
        world.step()


def test_same_seed_gives_the_same_trajectory_bit_for_bit() -> None:
    def trajectory(seed: int) -> list[tuple[float, ...]]:
        w = World(seed=seed)
        boat = w.add_boat(0, 0, 0.3)
        SimBoards(boat).command_thrusters(0.8, 0.5)
        out = []
        for _ in range(500):
            w.step()
            out.append((*boat.hull.body.position, boat.hull.body.angle))
        frame = SimBoards(boat).read()
        out.append(tuple(f.lat_deg for f in frame.gps))
        return out

    assert trajectory(5) == trajectory(5)
    assert trajectory(5)[-1] != trajectory(6)[-1]  # the GPS noise follows the seed


def test_with_thrusters_off_a_boat_drifts_at_the_current() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec(0.3, math.radians(135))), seed=1)
    boat = w.add_boat(0, 0, 1.0)
    run(w, 60.0)
    vx, vy = boat.hull.body.velocity
    c = 0.3 / math.sqrt(2)
    assert math.isclose(vx, c, abs_tol=0.005) and math.isclose(vy, -c, abs_tol=0.005)


def test_top_speed_matches_the_data_sheet() -> None:
    spec = HullSpec()
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    boat = w.add_boat(0, 0, 0.0)
    SimBoards(boat).command_thrusters(1.0, 1.0)
    run(w, 40.0)
    # 2 T_max = X_u u + X_uu u^2 at steady state
    t = 2 * spec.max_thrust_ahead_n
    expected = (-spec.surge_lin + math.sqrt(spec.surge_lin**2 + 4 * spec.surge_quad * t)) / (
        2 * spec.surge_quad)
    assert math.isclose(boat.hull.body.velocity.length, expected, rel_tol=0.01)
    assert abs(boat.hull.heading_rad) < 1e-6 or abs(boat.hull.heading_rad - 2 * math.pi) < 1e-6


def test_more_port_thrust_turns_to_starboard() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    boat = w.add_boat(0, 0, 0.0)
    SimBoards(boat).command_thrusters(0.8, 0.2)
    run(w, 2.0)
    assert boat.hull.yaw_rate_rad_s > 0
    assert 0 < boat.hull.heading_rad < math.pi


def test_sensors_report_at_the_papers_rates() -> None:
    w = World(seed=2)
    boat = w.add_boat(0, 0, 0.0)
    run(w, 10.0)
    frame = SimBoards(boat).read()
    assert len(frame.gps) == 20 and len(frame.compass) == 40 and len(frame.imu) == 1000
    accel_z = np.mean([s.accel_m_s2[2] for s in frame.imu])
    assert math.isclose(accel_z, -9.80665, abs_tol=0.02)  # gravity, z down


def test_gps_error_is_metre_level() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=3)
    boat = w.add_boat(0, 0, 0.0)
    run(w, 600.0)
    fixes = SimBoards(boat).read().gps
    err = [math.hypot(*w.frame.to_ne_m(f.lat_deg, f.lon_deg)) for f in fixes]
    assert 0.2 < float(np.sqrt(np.mean(np.square(err)))) < 3.0
