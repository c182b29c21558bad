"""Reels and latches: a docking contact makes the right boom, which pays out and then holds."""

from __future__ import annotations

import math

import numpy as np

from sim.containment import boom_lines, ring_polygon
from sim.environment import EnvironmentSpec
from sim.fleet import ContactSensor, Mooring, bow_anchor, stern_anchor
from sim.formation import MAX_CLOSING_M_S, Formation
from sim.hydrodynamics import HullSpec
from sim.scenarios import SCENARIOS
from sim.world import SimBoards, World, WorldSpec

CALM = WorldSpec(environment=EnvironmentSpec())


def run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / world.spec.dt_s)):
        world.step()


def run_until(world: World, done, limit_s: float) -> None:
    end = world.time_s + limit_s
    while not done():
        assert world.time_s < end, "timed out"
        world.step()


def end_gap_m(formation: Formation, k: int = 0) -> float:
    """Straight-line distance from the boom's reel (giver's stern) to its end (the bow)."""
    boom = formation.booms[k]
    return math.dist(boom.a.hull.body.local_to_world(stern_anchor(boom.a)),
                     boom.b.hull.body.local_to_world(bow_anchor(boom.b)))


def test_a_bow_first_contact_latches_the_targets_boom_which_pays_out_and_then_holds() -> None:
    w = World(CALM, seed=1)
    target = w.add_boat(0.0, 0.0, 0.0)  # heading north, its stern (reel) at north −0.5
    docker = w.add_boat(-2.0, 0.0, 0.0)  # astern of it, also heading north: bow at −1.5
    contacts = ContactSensor(w)
    Mooring(w, target)
    formation = Formation(w, contacts, [4.0, 4.0])
    SimBoards(docker).command_thrusters(0.3, 0.3)
    run_until(w, lambda: formation.latches, 20.0)
    (latch,) = formation.latches
    # The docker's bow touched the target's full reel: the target's boom, to the docker's bow.
    assert (latch.docker, latch.target, latch.giver, latch.receiver) == (1, 0, 0, 1)
    assert latch.refused == "" and 0.05 < latch.closing_speed_m_s < MAX_CLOSING_M_S
    assert not formation.reel_full(0) and formation.reel_full(1)
    assert not formation.bow_free(1) and formation.bow_free(0)
    (boom,) = formation.booms
    assert boom.a is target and boom.b is docker and boom.deployed_m <= 1.0

    # Full astern: the docker backs away and the boom comes off the target's reel.
    SimBoards(docker).command_thrusters(-1.0, -1.0)
    paid, gaps = [], []
    for _ in range(40):
        run(w, 0.5)
        paid.append(boom.deployed_m)
        gaps.append(end_gap_m(formation))
    assert paid == sorted(paid) and boom.fully_deployed
    # By hand: 4 m of boom in 0.5 m sections is 8 sections, no more, and the straight
    # line from reel to bow can never be longer than the boom (plus joint slack).
    assert len(boom.sections) == 8 and boom.deployed_m == 4.0
    assert max(gaps) <= 4.0 + 0.05
    assert gaps[-1] > 3.9  # pulled taut

    # Held: the docker keeps pulling and goes nowhere; the boom's end carries its pull.
    run(w, 10.0)
    start = docker.hull.body.position
    tensions = []
    sub_dt_s = w.spec.dt_s / w.spec.substeps
    for _ in range(200):
        w.step()
        tensions.append(boom.pin_b.impulse / sub_dt_s)
    assert math.dist(start, docker.hull.body.position) < 0.02
    # By hand: at rest in still water the hull has no drag, so the tension is the two
    # thrusters' full astern thrust, 2 × 8.4 N = 16.8 N (HullSpec.max_thrust_astern_n).
    pull_n = 2 * HullSpec().max_thrust_astern_n
    assert math.isclose(float(np.mean(tensions)), pull_n, rel_tol=0.05)
    assert max(abs(v) for s in boom.sections for v in s.velocity) < 0.05  # nothing flailing


def test_the_last_dock_gives_the_dockers_own_boom_to_the_first_boats_bow() -> None:
    # Three boats: 1 has already docked with 0 (0's boom to 1's bow); now 2 docks with 0,
    # bow to bow. 0's reel is empty, so 2's own boom goes to 0's bow: the ring-closing case.
    w = World(CALM, seed=2)
    first = w.add_boat(0.0, 0.0, 0.0)
    w.add_boat(-3.0, 0.0, 0.0)
    closer = w.add_boat(2.0, 0.0, math.pi)  # ahead of boat 0, facing it
    contacts = ContactSensor(w)
    Mooring(w, first)
    formation = Formation(w, contacts, [5.0] * 3)
    formation.latch(1, 0)
    SimBoards(closer).command_thrusters(0.3, 0.3)
    run_until(w, lambda: len(formation.latches) > 1, 20.0)
    latch = formation.latches[1]
    assert (latch.docker, latch.target, latch.giver, latch.receiver) == (2, 0, 2, 0)
    assert formation.booms[1].a is closer and formation.booms[1].b is first


def test_a_side_bump_and_a_fast_ram_make_no_boom() -> None:
    w = World(CALM, seed=3)
    w.add_boat(0.0, 0.0, 0.0)
    striker = w.add_boat(0.0, -0.8, math.pi / 2)  # heading east, bow 5 cm off its side
    bumper = w.add_boat(0.0, 1.0, 0.0)  # alongside, to starboard
    contacts = ContactSensor(w)
    formation = Formation(w, contacts, [5.0] * 3)
    striker.hull.body.velocity = (1.2, 0.0)  # rams bow-first, faster than a latch takes
    run_until(w, lambda: formation.latches, 5.0)
    assert "closing at" in formation.latches[0].refused and not formation.booms
    bumper.hull.body.position = (1.0, 0.0)
    bumper.hull.body.velocity = (-0.3, 0.0)  # side to side
    run_until(w, lambda: len(formation.latches) > 1 or w.time_s > 8.0, 10.0)
    refusals = [la.refused for la in formation.latches]
    assert not formation.booms and all(refusals)


def test_two_boats_already_joined_do_not_latch_again_in_a_bigger_formation() -> None:
    w = World(CALM, seed=4)
    for i in range(4):
        w.add_boat(0.0, 3.0 * i, 0.0)
    formation = Formation(w, ContactSensor(w), [5.0] * 4)
    assert formation.latch(1, 0).giver == 0
    assert formation.latch(1, 0).refused == "already joined by a boom"
    assert formation.latch(3, 2).giver == 2
    # 3's reel is full, so 3's boom would go to 1's bow, which already holds 0's.
    assert formation.latch(1, 3).refused == "boat 2's bow already holds a boom"
    assert formation.latch(2, 0).refused == "both reels are empty"
    assert [(b.a.index, b.b.index) for b in formation.booms] == [(0, 1), (2, 3)]


def test_two_boats_alone_close_a_ring_of_two_with_the_second_contact() -> None:
    w = World(CALM, seed=4)
    w.add_boat(0.0, 0.0, 0.0)
    w.add_boat(-3.0, 0.0, 0.0)
    formation = Formation(w, ContactSensor(w), [5.0, 5.0])
    assert ring_polygon(boom_lines(formation.booms)) is None
    assert (formation.latch(1, 0).giver, formation.latch(1, 0).giver) == (0, 1)
    assert [(b.a.index, b.b.index) for b in formation.booms] == [(0, 1), (1, 0)]
    assert ring_polygon(boom_lines(formation.booms)) is not None


def test_a_deployed_ten_metre_boom_adds_nine_newtons_in_a_third_of_a_knot() -> None:
    """The boom's drag, as the two moorings feel it, against the hand calculation."""
    current_m_s = 0.3
    env = EnvironmentSpec(current_m_s, math.radians(90))  # flowing east, steady

    def mooring_pull_n(boom: bool) -> np.ndarray:
        w = World(WorldSpec(environment=env), seed=5)
        # Two boats heading north 8 m apart across the current: 1's bow 7 m from 0's stern.
        a = w.add_boat(4.0, 0.0, 0.0)
        b = w.add_boat(-4.0, 0.0, 0.0)
        for boat in (a, b):
            Mooring(w, boat, stiffness_n_m=40.0)
        anchors = [np.array(boat.hull.body.position) for boat in (a, b)]
        if boom:
            formation = Formation(w, ContactSensor(w), [10.0, 10.0])
            formation.latch(1, 0)
        run(w, 120.0)
        force = np.zeros(2)
        for _ in range(100):
            w.step()
            for boat, anchor in zip((a, b), anchors, strict=True):  # Hooke: F = k Δx at rest
                force += 40.0 * (np.array(boat.hull.body.position) - anchor) / 100
        return force

    drag_n = mooring_pull_n(True) - mooring_pull_n(False)
    # By hand: at rest the water passes every metre of boom at 0.3 m/s, and the linear
    # drag is 3.0 N s/m² (Boom.DRAG_N_S_M) × 10 m × 0.3 m/s = 9 N, downstream (east).
    # (Not the north part: the boom's pull yaws the hulls a few degrees, and a yawed hull
    # beam-on to the current drags a little along its length too.)
    assert math.isclose(drag_n[0], 3.0 * 10.0 * current_m_s, rel_tol=0.1), drag_n


def test_the_batched_drag_moves_booms_and_oil_exactly_as_the_per_body_loop() -> None:
    from sim.fleet import LinearDrag, OilSlick

    def trajectory(use_batch: bool) -> np.ndarray:
        w = World(WorldSpec(environment=SCENARIOS["river"].environment), seed=6)
        LinearDrag.of(w, use_batch=use_batch)
        a, b = w.add_boat(3.0, 0.0, 0.0), w.add_boat(-3.0, 0.0, 0.0)
        formation = Formation(w, ContactSensor(w), [8.0, 8.0])
        formation.latch(1, 0)
        oil = OilSlick(w, (2.0, 0.0), 1.0, 50, np.random.default_rng(1))
        run(w, 20.0)
        sections = [tuple(s.position) for s in formation.booms[0].sections]
        return np.vstack((oil.positions_en_m(), sections, [a.hull.body.position,
                                                           b.hull.body.position]))

    assert np.array_equal(trajectory(True), trajectory(False))  # bit for bit


def test_two_boats_loitering_in_the_river_hold_station_with_a_boom_between_them() -> None:
    """The companion's LOITER, each boat with its end of a deployed 10 m boom, judged by
    ground truth. Measured over 3 minutes (seed 4): mean distance from the loiter point
    4.15 and 3.17 m with the boom, 4.22 and 3.31 m without it (the GPS's wandering error
    is most of it); the boom's pull at the stern or bow, 0.5 m off the centre, is a
    steady yaw moment the yaw loop answers with about 0.6 of differential thrust."""
    from companion.autopilot import Autopilot
    from companion.modes import Mode
    from mission.store import MissionStore
    from params import ParamStore
    from params.catalog import all_params

    w = World(WorldSpec(environment=SCENARIOS["river"].environment), seed=4)
    boats = [w.add_boat(4.0, 0.0, 0.0), w.add_boat(-4.0, 0.0, 0.0)]
    aps = [Autopilot(ParamStore(all_params(), None), SimBoards(b), w.clock, MissionStore(None))
           for b in boats]
    formation = Formation(w, ContactSensor(w), [10.0, 10.0])
    formation.latch(1, 0, deployed=True)

    def run(seconds: float) -> None:
        for _ in range(round(seconds / w.spec.dt_s)):
            w.step()
            for ap in aps:
                ap.step()

    run(3.0)
    for ap in aps:
        assert ap.arm().accepted and ap.set_mode(Mode.LOITER).accepted
    holds = [np.array(b.north_east_m) for b in boats]
    run(60.0)
    errors: list[list[float]] = [[], []]
    for _ in range(120):
        run(1.0)
        for k, b in enumerate(boats):
            errors[k].append(float(np.linalg.norm(np.array(b.north_east_m) - holds[k])))
    assert formation.booms[0].fully_deployed
    for e in errors:
        assert np.mean(e) < 5.0 and max(e) < 8.5, (np.mean(e), max(e))
