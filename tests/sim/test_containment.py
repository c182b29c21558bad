"""A ring of booms round a spill in the river: closed only when the last boom latches,
and the oil stays in it (the physics half of issue 11's SITL ring)."""

from __future__ import annotations

import math

import numpy as np

from sim.containment import BoomLine, fraction_inside, measure, ring_order, ring_polygon
from sim.fleet import ContactSensor, Mooring, OilSlick, inside
from sim.formation import Formation
from sim.scenarios import SCENARIOS
from sim.world import World, WorldSpec

RING_RADIUS_M = 6.0
BOOM_M = 10.0


def moored_ring(world: World, boats: int) -> Formation:
    """Boats on a circle, each heading anticlockwise: boat k's stern faces boat k + 1's bow
    (clockwise), where boom k will run."""
    for i in range(boats):
        a = 2 * math.pi * i / boats  # bearing from the centre, clockwise from north
        boat = world.add_boat(RING_RADIUS_M * math.cos(a), RING_RADIUS_M * math.sin(a),
                              a - math.pi / 2)
        Mooring(world, boat)
    return Formation(world, ContactSensor(world), [BOOM_M] * boats)


def test_four_moored_boats_close_a_ring_that_holds_the_oil_for_ten_minutes_in_the_river(
) -> None:
    w = World(WorldSpec(environment=SCENARIOS["river"].environment, dt_s=0.05), seed=3)
    formation = moored_ring(w, 4)
    oil = OilSlick(w, (0.0, 0.0), 0.4 * RING_RADIUS_M, 200, np.random.default_rng(7))
    start = oil.positions_en_m().mean(axis=0)
    # The chain as the contract runs it: 1 docks with 0, 2 with 1, 3 with 2, 3 with 0.
    for docker, target in ((1, 0), (2, 1), (3, 2)):
        assert formation.latch(docker, target).refused == ""
        assert measure(w.time_s, formation.booms, oil.positions_en_m()).ring_en_m is None
        for _ in range(200):  # 10 s each: the booms settle and pay out in the current
            w.step()
    closing = formation.latch(3, 0)
    assert (closing.giver, closing.receiver) == (3, 0)  # 0's boom is out: 3 gives its own
    state = measure(w.time_s, formation.booms, oil.positions_en_m())
    assert state.closed and state.fraction_inside == 1.0
    for _ in range(round(600.0 / w.spec.dt_s)):
        w.step()
    pos = oil.positions_en_m()
    state = measure(w.time_s, formation.booms, pos)
    assert state.closed and state.fraction_inside >= 0.95
    # Independent of containment's polygon: the even-odd rule on the booms' own points,
    # round the ring by hand (boom k ends at boat k + 1's bow, boom k + 1 starts at its
    # stern).
    by_hand = [p for k in range(4) for p in formation.booms[k].points_en_m()]
    assert inside(pos, by_hand).mean() >= 0.95
    # The current pushed the oil downstream (east) against the booms there (the chain
    # closed upstream, as the contract plans it), and the booms all paid out fully.
    assert pos.mean(axis=0)[0] - start[0] > 2.0
    assert all(b.fully_deployed for b in formation.booms)


def test_a_chain_is_open_until_it_closes_on_itself() -> None:
    def line(giver: int, receiver: int) -> BoomLine:
        return BoomLine(giver, receiver, ((giver, 0.0), (receiver, 1.0)), 1.0, 1.0)

    assert ring_polygon([line(0, 1), line(1, 2)]) is None
    assert ring_polygon([line(0, 1), line(1, 2), line(2, 3)]) is None
    order = ring_order([line(2, 0), line(0, 1), line(1, 2), line(5, 6)])
    assert order is not None and [b.giver for b in order] == [2, 0, 1]
    two = ring_polygon([line(0, 1), line(1, 0)])
    assert two == [(0, 0.0), (1, 1.0), (1, 0.0), (0, 1.0)]


def test_fraction_inside_counts_a_square_by_hand() -> None:
    square = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
    pts = np.array([[1.0, 1.0], [0.5, 1.5], [3.0, 1.0], [-1.0, -1.0]])
    assert fraction_inside(square, pts) == 0.5
    assert fraction_inside(None, pts) == 0.0
    # A bow-tie (a boom crossing its neighbour): the two lobes count, as even-odd says.
    bow_tie = [(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 2.0)]
    lobes = np.array([[1.0, 0.5], [1.0, 1.5], [0.2, 1.0], [1.8, 1.0]])
    assert fraction_inside(bow_tie, lobes) == float(inside(lobes, bow_tie).mean())
