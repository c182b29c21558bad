"""Many boats in one world: contact, booms that unreel, and oil held inside a boom ring."""

from __future__ import annotations

import math

import numpy as np

from sim.environment import EnvironmentSpec
from sim.fleet import Boom, ContactSensor, Mooring, OilSlick, inside
from sim.scenarios import SCENARIOS
from sim.world import SimBoards, World, WorldSpec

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
    _booms, oil = closed_ring(w, 4, 6.0, 10.0, leave_gap=True)
    run(w, 300.0)
    full = [b.hull.body.position for b in w.boats]
    polygon = [tuple(p) for p in full]
    assert not inside(oil.positions_en_m(), polygon).all()
