"""A ring of booms round a spill in the river: closed only when the last boom latches,
and the oil stays in it (the physics half of issue 11's SITL ring)."""

from __future__ import annotations

import math

import numpy as np

from companion.geo import wrap_pi
from sim.containment import (
    BoomLine,
    boom_lines,
    fraction_inside,
    measure,
    ring_order,
    ring_polygon,
)
from sim.fleet import (
    ContactSensor,
    Mooring,
    OilSlick,
    bow_anchor,
    inside,
    sample_disc,
    stern_anchor,
)
from sim.formation import RELEASE_INSIDE, Formation, Latch
from sim.scenarios import SCENARIOS
from sim.world import SimBoat, World, WorldSpec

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


class Tow:
    """A scripted boat: its mooring's anchor walks at a steady speed and the hull follows
    on the spring; its heading spring turns it to face where it goes."""

    def __init__(self, world: World, boat: SimBoat, mooring: Mooring) -> None:
        self.world, self.boat, self.mooring = world, boat, mooring

    def turn_to(self, point_en_m: tuple[float, float]) -> None:
        body = self.boat.hull.body
        self.face(math.atan2(point_en_m[1] - body.position.y, point_en_m[0] - body.position.x))

    def face(self, angle_rad: float) -> None:
        """Turn to pymunk's `angle_rad` (anticlockwise from east) and wait 8 s."""
        body = self.boat.hull.body
        angle = body.angle + wrap_pi(angle_rad - body.angle)
        self.mooring.heading.rest_angle = -angle  # the spring holds a.angle − b.angle
        for _ in range(round(8.0 / self.world.spec.dt_s)):
            self.world.step()

    def go(self, goal_en_m: tuple[float, float], speed_m_s: float, until=None) -> None:
        """Walk the anchor to `goal_en_m` and give the hull 10 s to settle there, or
        stop as soon as `until()`."""
        spring = self.mooring.spring
        dt = self.world.spec.dt_s
        limit = self.world.time_s + 120.0
        settle = round(10.0 / dt)
        while not (until and until()) and settle > 0:
            assert self.world.time_s < limit, "the tow never got there"
            ax, ay = spring.anchor_a
            dx, dy = goal_en_m[0] - ax, goal_en_m[1] - ay
            d = math.hypot(dx, dy)
            if d > 0:
                step = min(d, speed_m_s * dt)
                spring.anchor_a = (ax + dx / d * step, ay + dy / d * step)
            elif until is None:
                settle -= 1
            self.world.step()


def dock(tows: list[Tow], formation: Formation, docker: int, point_en_m, station_en_m,
         outward_en_m: tuple[float, float]) -> Latch:
    """Docker is towed to 1.5 m out from the point along `outward_en_m` (the target's
    axis), turns to it, is towed in bow-first at 0.3 m/s until a latch is made, and back
    to its station as the boom pays out; then faces along the ring again. The latch made
    on the first touch."""
    tow = tows[docker]
    heading = -tow.mooring.heading.rest_angle
    tow.go((point_en_m[0] + 1.5 * outward_en_m[0], point_en_m[1] + 1.5 * outward_en_m[1]),
           0.3)
    tow.turn_to(point_en_m)
    body = tow.boat.hull.body
    bx, by = point_en_m[0] - body.position.x, point_en_m[1] - body.position.y
    d = math.hypot(bx, by)
    # The bow (0.5 m ahead of the centre) aimed 0.2 m into the target: it must touch.
    goal = (point_en_m[0] - bx / d * 0.3, point_en_m[1] - by / d * 0.3)
    latches = len(formation.latches)
    tow.go(goal, 0.3, until=lambda: len(formation.latches) > latches)
    first = formation.latches[latches]
    tow.go(station_en_m, 0.3)
    tow.face(heading)
    return first


def test_four_scripted_boats_dock_round_a_spill_and_the_ring_holds_the_oil_in_the_river(
) -> None:
    w = World(WorldSpec(environment=SCENARIOS["river"].environment, dt_s=0.05), seed=3)
    # The closing boat 3 carries boat 2's boom on its bow to boat 0's bow, across the
    # diameter from boat 2's stern: so 2R must be within a boom (R = 6 m, boats 8.5 m
    # apart, a 0.8 fill, would leave boat 3 held 2 m short by that boom). R = 4.6 m.
    radius_m = 4.6
    boats, moorings = [], []
    for i in range(4):
        a = 2 * math.pi * i / 4
        boats.append(w.add_boat(radius_m * math.cos(a), radius_m * math.sin(a),
                                a - math.pi / 2))
        moorings.append(Mooring(w, boats[-1]))
    stations = [tuple(b.hull.body.position) for b in boats]
    formation = Formation(w, ContactSensor(w), [BOOM_M] * 4)
    tows = [Tow(w, b, m) for b, m in zip(boats, moorings, strict=True)]
    def stern(k: int) -> tuple[float, float]:
        return tuple(boats[k].hull.body.local_to_world(stern_anchor(boats[k])))

    def bow(k: int) -> tuple[float, float]:
        return tuple(boats[k].hull.body.local_to_world(bow_anchor(boats[k])))

    # The contract's chain: 1 docks with 0, 2 with 1, 3 with 2 (each at its target's
    # stern reel), and 3 closes with 0 (at 0's bow: 0's boom is out, 3 gives its own).
    def axis(k: int) -> tuple[float, float]:  # the way boat k's bow points
        a = boats[k].hull.body.angle
        return math.cos(a), math.sin(a)

    for k in (1, 2, 3):  # in from astern of the target
        back = axis(k - 1)
        latch = dock(tows, formation, k, stern(k - 1), stations[k], (-back[0], -back[1]))
        assert (latch.docker, latch.giver, latch.receiver) == (k, k - 1, k), latch
        assert ring_polygon(boom_lines(formation.booms)) is None
    latch = dock(tows, formation, 3, bow(0), stations[3], axis(0))  # in from ahead of it
    assert (latch.docker, latch.giver, latch.receiver) == (3, 3, 0), latch
    # Four booms; any other touch was a bounce off a partner already joined.
    assert [(b.a.index, b.b.index) for b in formation.booms] == [(0, 1), (1, 2), (2, 3), (3, 0)]
    assert {la.refused for la in formation.latches} <= {"", "already joined by a boom"}
    assert ring_polygon(boom_lines(formation.booms)) is not None
    # Closed at 4.6 m the booms are slack (5.5 m apart on 10 m), and the current blows
    # the upstream ones into the ring: the boats move out to 6 m, 7.5 m stern to bow.
    for tow, (x, y) in zip(tows, stations, strict=True):
        tow.go((x * 6.0 / radius_m, y * 6.0 / radius_m), 0.3)
    # The river carries oil 18 m a minute, and this chain took five: the spill is laid
    # inside the ring now (a world file's "release": "ring_closed" does it at closing).
    oil = OilSlick(w, (0.0, 0.0), 1.8, 200, np.random.default_rng(7))
    state = measure(w.time_s, formation.booms, oil.positions_en_m())
    assert state.closed and state.fraction_inside == 1.0, state.fraction_inside
    for _ in range(round(600.0 / w.spec.dt_s)):  # ten minutes
        w.step()
    state = measure(w.time_s, formation.booms, oil.positions_en_m())
    assert state.closed and state.fraction_inside >= 0.95, state.fraction_inside
    # Independent of containment's polygon: the even-odd rule on the booms' own points,
    # round the ring by hand (boom k ends at boat k + 1's bow, boom k + 1 starts at its
    # stern).
    pos = oil.positions_en_m()
    by_hand = [p for k in range(4) for p in formation.booms[k].points_en_m()]
    assert inside(pos, by_hand).mean() >= 0.95
    assert all(b.fully_deployed for b in formation.booms)
    assert pos.mean(axis=0)[0] > 2.0  # the current pushed it downstream, onto the boom


def test_oil_released_at_closing_goes_in_the_water_with_the_last_boom() -> None:
    w = World(WorldSpec(environment=SCENARIOS["calm"].environment), seed=3)
    formation = moored_ring(w, 4)
    formation.release_oil_when_closed(
        sample_disc((0.0, 0.0), 2.0, 50, np.random.default_rng(1)))
    for docker, target in ((1, 0), (2, 1), (3, 2)):
        formation.latch(docker, target, deployed=True)
        w.step()
        assert formation.oil is None
    formation.latch(3, 0, deployed=True)
    assert formation.oil is not None and len(formation.oil.particles) == 50
    w.step()
    assert measure(w.time_s, formation.booms, formation.oil.positions_en_m()).fraction_inside == 1


def test_oil_waits_until_the_closed_ring_walls_in_its_place() -> None:
    # The same closed moored ring (radius 6 m) twice. Oil whose place straddles a boom
    # (a disc of 2 m centred on boat 0, 6 m north: about half of it inside) is not
    # laid though the ring is closed, however long it stays so; oil at the centre is
    # laid at the closing latch.
    for centre, laid in (((0.0, 6.0), False), ((0.0, 0.0), True)):
        w = World(WorldSpec(environment=SCENARIOS["calm"].environment), seed=3)
        formation = moored_ring(w, 4)
        points = sample_disc(centre, 2.0, 200, np.random.default_rng(1))
        formation.release_oil_when_closed(points)
        for docker, target in ((1, 0), (2, 1), (3, 2), (3, 0)):
            formation.latch(docker, target, deployed=True)
        assert ring_order(boom_lines(formation.booms))
        for _ in range(round(3.0 / w.spec.dt_s)):
            w.step()
        inside = fraction_inside(ring_polygon(boom_lines(formation.booms)), points)
        assert (formation.oil is not None) is laid, inside
        assert (inside >= RELEASE_INSIDE) is laid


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
    # A bow-tie (a boom crossing its neighbour): the two lobes are walled in, the water
    # above and below the crossing is open.
    bow_tie = [(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 2.0)]
    lobes = np.array([[0.2, 1.0], [1.8, 1.0]])
    open_water = np.array([[1.0, 0.5], [1.0, 1.5]])
    assert fraction_inside(bow_tie, lobes) == 1.0
    assert fraction_inside(bow_tie, open_water) == 0.0


def test_oil_in_a_pocket_the_boom_wraps_twice_is_contained() -> None:
    """The river run's case: a boom leaves its reel, loops back across its neighbour's end
    and on round the ring, so a pocket by the stern is walled in twice. Even-odd calls the
    pocket outside; the oil there cannot reach open water, so it is held."""
    # A 10 m square ring whose top side curls: back west along y = 10 to x = 5, down,
    # east, and up across itself at (7, 10), then west along y = 11 to the corner.
    ring = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (5.0, 10.0), (5.0, 8.0), (7.0, 8.0),
            (7.0, 11.0), (0.0, 11.0)]
    pocket = np.array([[6.0, 9.0]])  # inside the curl and the square: wrapped twice
    assert not inside(pocket, ring).all()  # what the even-odd rule said
    assert fraction_inside(ring, pocket) == 1.0
    assert fraction_inside(ring, np.array([[6.0, 10.5], [2.0, 10.5], [5.0, 5.0]])) == 1.0
    assert fraction_inside(ring, np.array([[9.0, 10.5], [11.0, 5.0], [5.0, 12.0]])) == 0.0
