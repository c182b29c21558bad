"""The maneuvering model against its own data sheet and equilibria."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import fsolve

from sim.environment import EnvironmentSpec
from sim.hydrodynamics import HullSpec, acceleration, thruster_forces
from sim.world import SimBoards, SimBoat, World, WorldSpec

CALM = WorldSpec(environment=EnvironmentSpec())


def run(world: World, seconds: float, each=None) -> None:  # type: ignore[no-untyped-def]
    for _ in range(round(seconds / world.spec.dt_s)):
        world.step()
        if each:
            each()


def steady_turn(spec: HullSpec, left: float, right: float) -> tuple[float, float, float]:
    """(u, v, r) at which the model's accelerations vanish for these demands."""
    tau = thruster_forces(left, right, spec)
    nu, _, ok, msg = fsolve(lambda nu: acceleration(spec, *nu, tau), [0.4, -0.1, 0.6],
                            full_output=True)
    assert ok == 1, msg
    return tuple(nu)


def test_top_speed_is_the_data_sheets() -> None:
    spec = HullSpec()
    assert math.isclose(spec.top_speed_m_s, 1.11, abs_tol=0.01)
    w = World(CALM, seed=1)
    boat = w.add_boat(0, 0, 0.0)
    SimBoards(boat).command_thrusters(1.0, 1.0)
    run(w, 40.0)
    assert math.isclose(boat.hull.body.velocity.length, spec.top_speed_m_s, rel_tol=0.005)


def test_turning_circle_matches_the_models_steady_turn() -> None:
    spec = HullSpec()
    u, v, r = steady_turn(spec, 1.0, 0.0)
    radius = math.hypot(u, v) / r
    w = World(CALM, seed=1)
    boat = w.add_boat(0, 0, 0.0)
    SimBoards(boat).command_thrusters(1.0, 0.0)
    run(w, 60.0)  # settle into the turn
    track: list[tuple[float, float]] = []
    run(w, 2 * math.pi / r, lambda: track.append(tuple(boat.hull.body.position)))
    pts = np.array(track)
    centre = pts.mean(axis=0)
    measured = np.linalg.norm(pts - centre, axis=1).mean()
    assert math.isclose(measured, radius, rel_tol=0.03)
    assert math.isclose(boat.hull.yaw_rate_rad_s, r, rel_tol=0.01)
    assert math.isclose(2 * radius, 3.7, abs_tol=0.05)  # the data sheet's diameter


def test_added_mass_makes_the_boat_slower_to_start() -> None:
    heavy, light = HullSpec(), HullSpec(added_mass_surge_kg=0.0)
    tau = thruster_forces(1.0, 1.0, heavy)
    assert acceleration(heavy, 0, 0, 0, tau)[0] < acceleration(light, 0, 0, 0, tau)[0]
    assert math.isclose(acceleration(heavy, 0, 0, 0, tau)[0], 24.0 / 16.5)


def test_beam_wind_pushes_the_boat_downwind_and_it_drifts() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec(wind_speed_m_s=8.0,
                                                    wind_from_rad=math.radians(90))), seed=1)
    boat = w.add_boat(0, 0, 0.0)  # heading north, wind from the east
    run(w, 30.0)
    assert boat.hull.body.velocity.x < -0.05  # blown west


def test_waves_rock_the_boat_and_the_imu_feels_it() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec(wave_height_m=0.3)), seed=4)
    boat = w.add_boat(0, 0, 0.0)
    rolls, pitches = [], []
    run(w, 20.0, lambda: (rolls.append(boat.roll_rad), pitches.append(boat.pitch_rad)))
    assert np.std(pitches) > math.radians(1) and np.std(rolls) > math.radians(0.2)
    imu = SimBoards(boat).read().imu
    assert np.std([s.accel_m_s2[0] for s in imu]) > 0.1  # gravity seen through the pitch


def test_current_varies_slowly_in_the_river() -> None:
    from sim.scenarios import SCENARIOS

    w = World(WorldSpec(environment=SCENARIOS["river"].environment), seed=2)
    speeds = []
    run(w, 600.0, lambda: speeds.append(math.hypot(*w.environment.current_en_m_s)))
    assert 0.2 < np.mean(speeds) < 0.4 and np.std(speeds) > 0.005
    assert abs(speeds[100] - speeds[101]) < 1e-3  # slow: no jumps step to step


def kinetic_energy_j(boat: SimBoat, spec: HullSpec) -> float:
    """½ νᵀ (M_RB + M_A) ν from the body's true velocity, for calm water."""
    u, v = boat.hull.body_velocity((0.0, 0.0))
    r = boat.hull.yaw_rate_rad_s
    return 0.5 * ((spec.mass_kg + spec.added_mass_surge_kg) * u * u
                  + (spec.mass_kg + spec.added_mass_sway_kg) * v * v
                  + (spec.inertia_kg_m2 + spec.added_inertia_yaw_kg_m2) * r * r)


def test_kinetic_energy_never_rises_with_the_thrusters_off() -> None:
    spec = HullSpec()
    w = World(CALM, seed=1)
    boat = w.add_boat(0, 0, 0.0)
    # Heading north at 1 m/s ahead, 0.3 m/s to starboard (east), turning to starboard.
    boat.hull.body.velocity = (0.3, 1.0)
    boat.hull.body.angular_velocity = -0.8
    energies = [kinetic_energy_j(boat, spec)]
    run(w, 30.0, lambda: energies.append(kinetic_energy_j(boat, spec)))
    rises = np.diff(energies)
    assert rises.max() <= 1e-12 * energies[0]
    assert energies[-1] < 1e-3 * energies[0]  # and the water took nearly all of it


def test_straight_running_at_full_thrust_holds_course_in_the_lakes_current() -> None:
    from sim.scenarios import SCENARIOS

    spec = HullSpec()
    lake = WorldSpec(environment=SCENARIOS["lake"].environment)
    for nudge_rad_s in (0.0, 1e-6):
        w = World(lake, seed=1)
        boat = w.add_boat(0, 0, 0.0)
        boat.hull.body.angular_velocity = -nudge_rad_s
        SimBoards(boat).command_thrusters(1.0, 1.0)
        off_deg = []
        for _ in range(round(60.0 / w.spec.dt_s)):
            w.step()
            off_deg.append(math.degrees(abs(math.remainder(boat.hull.heading_rad, 2 * math.pi))))
        assert max(off_deg) < 5.0, (nudge_rad_s, max(off_deg))
        current = w.environment.current_en_m_s
        u, v = boat.hull.body_velocity(current)
        assert math.isclose(math.hypot(u, v), spec.top_speed_m_s, rel_tol=0.01)
        assert math.isclose(spec.top_speed_m_s, 1.11, abs_tol=0.01)  # the data sheet


def sway_yaw_jacobian(spec: HullSpec, u: float) -> np.ndarray:
    """∂(v̇, ṙ)/∂(v, r) at straight running with speed u, by central differences."""
    surge_drag = spec.surge_lin * u + spec.surge_quad * u * abs(u)
    tau = (surge_drag, 0.0, 0.0)
    jac = np.zeros((2, 2))
    h = 1e-6
    for j in range(2):
        plus, minus = [u, 0.0, 0.0], [u, 0.0, 0.0]
        plus[j + 1] += h
        minus[j + 1] -= h
        a_plus = acceleration(spec, *plus, tau)
        a_minus = acceleration(spec, *minus, tau)
        jac[:, j] = [(a_plus[i] - a_minus[i]) / (2 * h) for i in (1, 2)]
    return jac


def test_straight_running_is_stable_across_the_speed_range() -> None:
    spec = HullSpec()
    for u in np.linspace(0.0, spec.top_speed_m_s, 25):
        eig = np.linalg.eigvals(sway_yaw_jacobian(spec, float(u)))
        assert eig.real.max() < -0.3, (u, eig)
    # The simulator agrees: a yaw kick at speed dies away instead of growing into a turn.
    for demand in (0.3, 0.6, 1.0):
        w = World(CALM, seed=1)
        boat = w.add_boat(0, 0, 0.0)
        SimBoards(boat).command_thrusters(demand, demand)
        run(w, 30.0)
        boat.hull.body.angular_velocity = -0.1
        run(w, 15.0)
        u, v = boat.hull.body_velocity((0.0, 0.0))
        assert abs(boat.hull.yaw_rate_rad_s) < 1e-3 and abs(v) < 1e-3, (demand, v)
