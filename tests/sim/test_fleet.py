"""Many boats in one world: contact, booms that unreel, and oil held inside a boom ring."""

from __future__ import annotations

import math

import numpy as np

from sim.environment import EnvironmentSpec
from sim.fleet import Boom, ContactSensor, Mooring, OilSlick, inside
from sim.hydrodynamics import HullSpec
from sim.scenarios import SCENARIOS
from sim.world import SimBoards, SimBoat, World, WorldSpec

CALM = WorldSpec(environment=EnvironmentSpec())


def run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / world.spec.dt_s)):
        world.step()


def test_contact_sensor_reports_docking_only_on_contact() -> None:
    w = World(CALM, seed=1)
    target = w.add_boat(5.0, 0.0, math.pi)  # facing us, 5 m ahead
    chaser = w.add_boat(0.0, 0.0, 0.0)
    sensor = ContactSensor(w)
    Mooring(w, target)
    SimBoards(chaser).command_thrusters(0.5, 0.5)
    run(w, 2.0)
    assert not sensor.docked(0, 1) and sensor.events == []
    while not sensor.events and w.time_s < 20.0:
        w.step()
    assert sensor.docked(0, 1)  # touching now; pointed bows may glance off afterwards
    (first, *_) = sensor.events
    assert first.boats == (0, 1) and first.closing_speed_m_s > 0.1
    north = first.point_en_m[1]
    assert 3.5 < north < 4.6  # bow to bow, about half a hull short of the target's centre


def test_boom_pays_out_as_boats_separate_and_then_holds_them() -> None:
    w = World(CALM, seed=1)
    a = w.add_boat(0.0, 0.0, 0.0)  # A heads north; B lies astern of it, also heading north
    b = w.add_boat(-1.1, 0.0, 0.0)
    boom = Boom(w, a, b, length_m=6.0)
    assert boom.deployed_m == 0.5
    SimBoards(a).command_thrusters(0.6, 0.6)
    SimBoards(b).command_thrusters(-0.6, -0.6)
    paid = []
    for _ in range(30):
        run(w, 1.0)
        paid.append(boom.deployed_m)
    assert paid == sorted(paid) and boom.fully_deployed and boom.deployed_m == 6.0
    gap = math.dist(a.hull.body.position, b.hull.body.position)
    assert gap <= 6.0 + 1.0 + 0.2  # the boom's length plus the two half hulls, and no more


def closed_ring(world: World, boats: int, radius_m: float, boom_m: float,
                leave_gap: bool = False) -> tuple[list[Boom], OilSlick]:
    ring = []
    for i in range(boats):
        a = 2 * math.pi * i / boats
        # Each boat points clockwise round the ring: its stern to the boom of the one before.
        ring.append(world.add_boat(radius_m * math.cos(a), radius_m * math.sin(a),
                                   a + math.pi / 2))
    for boat in ring:
        Mooring(world, boat)
    pairs = [(ring[i], ring[(i + 1) % boats]) for i in range(boats)]
    if leave_gap:
        pairs = pairs[1:]
    booms = [Boom(world, a, b, boom_m, deployed=True) for a, b in pairs]
    oil = OilSlick(world, (0.0, 0.0), 0.4 * radius_m, 40, np.random.default_rng(7))
    return booms, oil


def ring_polygon(booms: list[Boom]) -> list[tuple[float, float]]:
    return [p for boom in booms for p in boom.points_en_m()]


def test_oil_stays_inside_a_closed_boom_ring_in_the_river_for_ten_minutes() -> None:
    w = World(WorldSpec(environment=SCENARIOS["river"].environment, dt_s=0.05), seed=3)
    booms, oil = closed_ring(w, 4, 6.0, 10.0)
    assert inside(oil.positions_en_m(), ring_polygon(booms)).all()
    start = oil.positions_en_m().mean(axis=0)
    run(w, 600.0)
    assert inside(oil.positions_en_m(), ring_polygon(booms)).all()
    # The current really did push the oil: it moved downstream and piled against the boom.
    assert oil.positions_en_m().mean(axis=0)[0] - start[0] > 2.0


def test_oil_escapes_a_ring_with_a_gap() -> None:
    w = World(WorldSpec(environment=SCENARIOS["river"].environment, dt_s=0.05), seed=3)
    booms, oil = closed_ring(w, 4, 6.0, 10.0, leave_gap=True)
    run(w, 300.0)
    pos = oil.positions_en_m()
    # The ring as if closed: the three booms, and a straight line across the gap. Oil
    # inside a closed ring stays inside this (the test above); here it has left it and
    # gone on downstream, past the ring's outermost point.
    ring = ring_polygon(booms)
    reach_m = max(math.hypot(*p) for p in ring)
    escaped = ~inside(pos, ring) & (np.hypot(pos[:, 0], pos[:, 1]) > reach_m + 1.0)
    assert escaped.sum() >= 0.75 * len(pos)


def test_a_moored_boat_beam_on_to_the_current_carries_the_sway_drag() -> None:
    spec = HullSpec()
    current_m_s = 0.3
    w = World(WorldSpec(environment=EnvironmentSpec(current_m_s, math.radians(90))), seed=1)
    boat = w.add_boat(0.0, 0.0, 0.0)  # heading north, the current flowing east: beam-on
    mooring = Mooring(w, boat)
    run(w, 60.0)
    sub_dt_s = w.spec.dt_s / w.spec.substeps
    tensions = []
    for _ in range(200):
        w.step()
        tensions.append(abs(mooring.spring.impulse) / sub_dt_s)  # what pymunk's spring applied
    # By hand: the water passes the hull sideways at 0.3 m/s, so D(ν)ν in sway is
    # Y_v v + Y_v|v| v² = 25 × 0.3 + 50 × 0.09 = 12 N.
    drag_n = spec.sway_lin * current_m_s + spec.sway_quad * current_m_s**2
    assert math.isclose(drag_n, 12.0)
    assert math.isclose(float(np.mean(tensions)), drag_n, rel_tol=0.10)


def test_a_struck_boat_moves_off_as_momentum_with_added_mass_says() -> None:
    spec = HullSpec()
    m_surge = spec.mass_kg + spec.added_mass_surge_kg
    m_sway = spec.mass_kg + spec.added_mass_sway_kg
    w = World(CALM, seed=1)
    target = w.add_boat(1.0, 0.0, math.pi / 2)  # heading east, its port side facing south
    striker = w.add_boat(0.2, 0.0, 0.0)  # heading north, bow 5 cm short of the target's side
    sensor = ContactSensor(w)
    striker.hull.body.velocity = (0.0, 0.5)
    speed_before = 0.5
    while not sensor.events:
        speed_before = striker.hull.body.velocity.y
        w.step()
        assert w.time_s < 1.0
    peak = 0.0
    for _ in range(50):
        w.step()
        peak = max(peak, target.hull.body.velocity.y)
    # By hand: the striker's surge momentum goes into its own surge and the target's
    # sway, with the hulls' restitution e = 0.1 × 0.1:
    #   v = (1 + e) m_surge u / (m_surge + m_sway) = 1.01 × 16.5 / 54 × u ≈ 0.31 u.
    e = 0.1 * 0.1
    expected = (1 + e) * m_surge * speed_before / (m_surge + m_sway)
    assert math.isclose(peak, expected, rel_tol=0.05), (peak, expected)


def test_kinetic_energy_never_rises_through_a_glancing_collision() -> None:
    spec = HullSpec()
    inertia = (spec.mass_kg + spec.added_mass_surge_kg, spec.mass_kg + spec.added_mass_sway_kg,
               spec.inertia_kg_m2 + spec.added_inertia_yaw_kg_m2)

    def energy_j(boats: list[SimBoat]) -> float:
        total = 0.0
        for boat in boats:  # ½ νᵀ (M_RB + M_A) ν, calm water
            u, v = boat.hull.body_velocity((0.0, 0.0))
            r = boat.hull.yaw_rate_rad_s
            total += 0.5 * (inertia[0] * u * u + inertia[1] * v * v + inertia[2] * r * r)
        return total

    w = World(CALM, seed=1)
    w.add_boat(1.0, 0.3, math.pi / 2 + 0.3)
    striker = w.add_boat(0.0, 0.0, 0.4)
    sensor = ContactSensor(w)
    striker.hull.body.velocity = (0.8 * math.sin(0.4), 0.8 * math.cos(0.4))
    striker.hull.body.angular_velocity = -0.3  # turning to starboard as it strikes
    energies = [energy_j(w.boats)]
    for _ in range(500):
        w.step()
        energies.append(energy_j(w.boats))
    assert sensor.events  # they did hit
    assert np.diff(energies).max() <= 0.0
