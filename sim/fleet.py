"""Bodies in the water besides the hulls: booms, oil, moorings, and the docking contact sensor.

Collision categories keep the physics cheap and the behaviour right: hulls hit hulls
and oil; boom sections hit oil only (they are pinned to the hulls they join); oil
particles hit booms and hulls but not each other.
"""

from __future__ import annotations

import itertools
import math
import weakref
from dataclasses import dataclass

import numpy as np
import pymunk

try:  # pymunk 7's batch interface (marked experimental there): the array path
    import pymunk.batch as batch

    _BATCH = hasattr(batch, "get_body_layout") and hasattr(batch, "set_space_bodies")
except ImportError:  # pragma: no cover - older pymunk: the per-body loop
    _BATCH = False

from sim.hull import HULL_COLLISION_TYPE
from sim.world import SimBoat, World

HULL, BOOM, OIL = 0b001, 0b010, 0b100
HULL_FILTER = pymunk.ShapeFilter(categories=HULL, mask=HULL | OIL)
BOOM_FILTER = pymunk.ShapeFilter(categories=BOOM, mask=OIL)
OIL_FILTER = pymunk.ShapeFilter(categories=OIL, mask=HULL | BOOM)


def stern_anchor(boat: SimBoat) -> tuple[float, float]:
    return (-boat.hull.spec.length_m / 2, 0.0)


def bow_anchor(boat: SimBoat) -> tuple[float, float]:
    return (boat.hull.spec.length_m / 2, 0.0)


@dataclass(frozen=True)
class Contact:
    time_s: float
    boats: tuple[int, int]
    point_en_m: tuple[float, float]
    closing_speed_m_s: float


class ContactSensor:
    """Reports hull-to-hull contact: the paper counts a docking only on contact."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.touching: set[tuple[int, int]] = set()
        self.events: list[Contact] = []
        world.space.on_collision(HULL_COLLISION_TYPE, HULL_COLLISION_TYPE, begin=self._begin,
                                 separate=self._separate)
        for boat in world.boats:
            boat.hull.shape.filter = HULL_FILTER

    def _pair(self, arbiter: pymunk.Arbiter) -> tuple[int, int]:
        a, b = arbiter.shapes
        return tuple(sorted((a.index, b.index)))  # type: ignore[attr-defined,return-value]

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        pair = self._pair(arbiter)
        self.touching.add(pair)
        a, b = arbiter.shapes
        rel = a.body.velocity - b.body.velocity
        points = arbiter.contact_point_set.points
        point = points[0].point_a if points else a.body.position
        self.events.append(Contact(self.world.time_s, pair, (point.x, point.y), rel.length))

    def _separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.touching.discard(self._pair(arbiter))

    def docked(self, a: int, b: int) -> bool:
        return tuple(sorted((a, b))) in self.touching

    def touching_any(self, boat: int, since_s: float = float("inf")) -> bool:
        """Boat `boat`'s hull touches another's, or touched it after `since_s`: what a
        latching contact switch on it reads (a bump between two reads is not missed)."""
        return any(boat in pair for pair in self.touching) or any(
            boat in ev.boats and ev.time_s > since_s for ev in reversed(self.events))


class Mooring:
    """Holds a boat on station with a soft spring to the bottom: a docking target at rest."""

    def __init__(self, world: World, boat: SimBoat, stiffness_n_m: float = 40.0,
                 damping_n_s_m: float = 30.0) -> None:
        body = boat.hull.body
        self.spring = pymunk.DampedSpring(world.space.static_body, body, tuple(body.position),
                                          (0.0, 0.0), 0.0, stiffness_n_m, damping_n_s_m)
        self.heading = pymunk.DampedRotarySpring(world.space.static_body, body, -body.angle,
                                                 20.0, 20.0)
        world.space.add(self.spring, self.heading)


class LinearDrag:
    """F = k (V_c − v): the water's linear drag on the small bodies (boom sections, oil).

    Applied once per world step, for all of them at once, as the exact solution of
    m v̇ = k (V_c − v) over the step: v ← v + (V_c − v)(1 − e^(−k dt / m)). That is
    unconditionally stable and, for the bodies here (k dt / m ≤ 0.04), within 2 % of the
    force applied every sub-step. pymunk's batch interface reads every body's velocity
    into one array and writes it back, so the cost is a few array operations a step
    rather than a Python call per body a sub-step (with 500 oil particles that loop took
    0.37 s per simulated second). Bodies not registered (the hulls) are written back
    unchanged, bit for bit (their factor is exactly 0). `spin_keep` < 1 damps a body's
    spin each sub-step (a boom section's yaw in the water).
    """

    _of: weakref.WeakKeyDictionary[World, LinearDrag] = weakref.WeakKeyDictionary()

    def __init__(self, world: World, use_batch: bool = _BATCH) -> None:
        """`use_batch` False: one body at a time (older pymunk), the same numbers."""
        self.world = world
        self.use_batch = use_batch
        self._bodies: list[tuple[pymunk.Body, float, float]] = []
        dt_s, substeps = world.spec.dt_s, world.spec.substeps
        self._substeps = substeps
        self._calls = 0
        self._factor: dict[int, tuple[float, float]] = {}
        """Body id -> (1 − e^(−k dt / m) for one step, spin kept over one step)."""
        self._dt_s = dt_s
        self._ids = np.zeros(0, np.uintp)
        self._rows = np.zeros((0, 3))
        if use_batch:
            f = batch.BodyFields
            self._fields = f.BODY_ID | f.VELOCITY | f.ANGULAR_VELOCITY
            self._fields_out = f.VELOCITY | f.ANGULAR_VELOCITY
            self._in, self._out = batch.Buffer(), batch.Buffer()
            lay_in = batch.get_body_layout(self._fields)
            lay_out = batch.get_body_layout(self._fields_out)
            assert lay_in.float_stride == lay_out.float_stride == 3
            self._cols = (lay_in[f.VELOCITY][0], lay_in[f.ANGULAR_VELOCITY][0])
            assert self._cols == (lay_out[f.VELOCITY][0], lay_out[f.ANGULAR_VELOCITY][0])
        world.on_substep(before=self._apply)

    @classmethod
    def of(cls, world: World, use_batch: bool = _BATCH) -> LinearDrag:
        """The world's one drag hook, made on first use (`use_batch` counts only then)."""
        drag = cls._of.get(world)
        if drag is None:
            drag = cls._of[world] = cls(world, use_batch)
        return drag

    def add(self, body: pymunk.Body, k_n_s_m: float, spin_keep: float = 1.0) -> None:
        """Drag `k_n_s_m` on `body`; `spin_keep` of its spin is kept each sub-step."""
        factor = (-math.expm1(-k_n_s_m * self._dt_s / body.mass), spin_keep ** self._substeps)
        self._factor[body.id] = factor
        self._bodies.append((body, *factor))

    def _apply(self, dt_s: float) -> None:
        self._calls += 1
        if not self._factor or (self._calls - 1) % self._substeps:
            return  # once a step, before its first sub-step
        if not self.use_batch:
            cx, cy = self.world.environment.current_en_m_s
            for body, f, spin in self._bodies:
                vx, vy = body.velocity
                body.velocity = (vx + (cx - vx) * f, vy + (cy - vy) * f)
                body.angular_velocity *= spin
            return
        buf = self._in
        buf.clear()
        batch.get_space_bodies(self.world.space, self._fields, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        if not np.array_equal(ids, self._ids):  # a body came or went: the rows moved
            self._ids = ids.copy()
            self._rows = np.array([self._factor.get(int(i), (0.0, 1.0)) for i in ids])
        data = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 3).copy()
        v, w = self._cols
        vel = data[:, v:v + 2]
        vel += (np.asarray(self.world.environment.current_en_m_s) - vel) * self._rows[:, :1]
        data[:, w] *= self._rows[:, 1]
        self._out.set_float_buf(data.ravel())
        batch.set_space_bodies(self.world.space, self._fields_out, self._out)


class Boom:
    """A containment boom between two boats: sections pinned end to end.

    Made at docking with one section out; as the boats separate, sections pay out of
    the reel on boat A (a slack line holds the chain to the reel until the next
    section is due), up to the boom's length, after which it is pinned to boat A and
    holds the boats together. Each section feels drag through the water and a light
    bending spring to its neighbour.
    """

    SECTION_MASS_KG = 0.4
    RADIUS_M = 0.05
    DRAG_N_S_M = 3.0
    """Linear drag per metre of boom, N s/m²: 9 N on a 10 m boom in a 0.3 m/s current."""
    SPIN_KEEP = 0.98
    """A section's spin kept each sub-step: the water's yaw damping of a floating log."""

    def __init__(self, world: World, boat_a: SimBoat, boat_b: SimBoat, length_m: float,
                 section_m: float = 0.5, deployed: bool = False,
                 initial_sections: int = 1) -> None:
        """`initial_sections` come off the reel at once (enough to span the gap at a
        latch); `deployed` lays the whole boom out."""
        self.world, self.a, self.b = world, boat_a, boat_b
        self.section_m = section_m
        self.max_sections = max(1, round(length_m / section_m))
        self.sections: list[pymunk.Body] = []  # from the reel (A) end to B
        self._joints: list[pymunk.Constraint] = []
        self._reel_line: pymunk.Constraint | None = None
        self._drag_hook = LinearDrag.of(world)
        start = self._world_anchor_a()
        end = self._world_anchor_b()
        count = self.max_sections if deployed else max(1, min(initial_sections,
                                                              self.max_sections))
        for p0, p1 in _lay_out(start, end, count, section_m):
            self._append_section(p0, p1)
        self._pin_chain()
        self._attach_reel(pinned=count >= self.max_sections)
        world.on_substep(after=self._pay_out)

    @property
    def deployed_m(self) -> float:
        return len(self.sections) * self.section_m

    @property
    def fully_deployed(self) -> bool:
        return len(self.sections) >= self.max_sections

    def points_en_m(self) -> list[tuple[float, float]]:
        """The boom's line from A to B, for tests and plots."""
        pts = [self._world_anchor_a()]
        pts += [tuple(s.local_to_world((-self.section_m / 2, 0))) for s in self.sections]
        pts += [tuple(self.sections[-1].local_to_world((self.section_m / 2, 0))),
                self._world_anchor_b()]
        return pts  # type: ignore[return-value]

    # ---------------------------------------------------------- building
    def _world_anchor_a(self) -> tuple[float, float]:
        return tuple(self.a.hull.body.local_to_world(stern_anchor(self.a)))  # type: ignore[return-value]

    def _world_anchor_b(self) -> tuple[float, float]:
        return tuple(self.b.hull.body.local_to_world(bow_anchor(self.b)))  # type: ignore[return-value]

    def _new_section(self, p0: tuple[float, float], p1: tuple[float, float]) -> pymunk.Body:
        half = self.section_m / 2
        moment = pymunk.moment_for_segment(self.SECTION_MASS_KG, (-half, 0), (half, 0),
                                           self.RADIUS_M)
        body = pymunk.Body(self.SECTION_MASS_KG, moment)
        body.position = ((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2)
        body.angle = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
        shape = pymunk.Segment(body, (-half, 0), (half, 0), self.RADIUS_M)
        shape.filter = BOOM_FILTER
        shape.friction = 0.3
        self.world.space.add(body, shape)
        self._drag_hook.add(body, self.DRAG_N_S_M * self.section_m, self.SPIN_KEEP)
        return body

    def _append_section(self, p0: tuple[float, float], p1: tuple[float, float]) -> None:
        self.sections.append(self._new_section(p0, p1))

    def _pin_chain(self) -> None:
        half = self.section_m / 2
        space = self.world.space
        for s0, s1 in zip(self.sections, self.sections[1:], strict=False):
            self._link(s0, s1)
        self.pin_b = pymunk.PivotJoint(self.sections[-1], self.b.hull.body, (half, 0),
                                       bow_anchor(self.b))
        """Where the boom's end is latched to B's bow; its impulse is the end's tension."""
        space.add(self.pin_b)

    def _link(self, s0: pymunk.Body, s1: pymunk.Body) -> None:
        half = self.section_m / 2
        joint = pymunk.PivotJoint(s0, s1, (half, 0), (-half, 0))
        bend = pymunk.DampedRotarySpring(s0, s1, 0.0, 0.5, 0.2)
        self.world.space.add(joint, bend)
        self._joints += [joint, bend]

    def _attach_reel(self, pinned: bool) -> None:
        space = self.world.space
        if self._reel_line is not None:
            space.remove(self._reel_line)
        half = self.section_m / 2
        anchor = stern_anchor(self.a)
        first = self.sections[0]
        if pinned:
            self._reel_line = pymunk.PivotJoint(self.a.hull.body, first, anchor, (-half, 0))
        else:
            self._reel_line = pymunk.SlideJoint(self.a.hull.body, first, anchor, (-half, 0),
                                                0.0, self.section_m)
        space.add(self._reel_line)

    @property
    def reel_line(self) -> pymunk.Constraint:
        """What holds the boom to A's reel: a slack line, then a pin once fully out."""
        assert self._reel_line is not None
        return self._reel_line

    # ----------------------------------------------------------- physics
    def _pay_out(self, dt_s: float) -> None:
        if self.fully_deployed:
            return
        reel = self._world_anchor_a()
        first = self.sections[0]
        start = first.local_to_world((-self.section_m / 2, 0))
        if math.dist(reel, start) < 0.9 * self.section_m:
            return
        # The next section comes off the reel, between it and the chain.
        section = self._new_section(reel, tuple(start))
        section.velocity = first.velocity
        self.sections.insert(0, section)
        self._link(section, first)
        self._attach_reel(pinned=self.fully_deployed)


def _lay_out(start: tuple[float, float], end: tuple[float, float], count: int,
             section_m: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Sections from start to end along a shallow arc (slack when longer than the gap)."""
    gap = math.dist(start, end)
    length = count * section_m
    ex, ey = end[0] - start[0], end[1] - start[1]
    nx, ny = (-ey / gap, ex / gap) if gap > 0 else (0.0, 1.0)
    sag = math.sqrt(max(0.0, (length / 2) ** 2 - (gap / 2) ** 2))  # a triangle's height
    pts = []
    for i in range(count + 1):
        t = i / count
        bulge = sag * math.sin(math.pi * t)
        pts.append((start[0] + ex * t + nx * bulge, start[1] + ey * t + ny * bulge))
    return list(itertools.pairwise(pts))


class OilSlick:
    """Floating oil as particles that drift with the current and are held back by booms."""

    RADIUS_M = 0.08
    MASS_KG = 0.05
    RELAX_S = 2.0

    def __init__(self, world: World, centre_en_m: tuple[float, float], radius_m: float,
                 count: int, rng: np.random.Generator) -> None:
        """`count` particles spread evenly over a disc."""
        self._place(world, sample_disc(centre_en_m, radius_m, count, rng))

    @classmethod
    def at(cls, world: World, points_en_m: np.ndarray) -> OilSlick:
        """One particle at each point (east, north), e.g. from `sample_polygon`."""
        slick = cls.__new__(cls)
        slick._place(world, points_en_m)
        return slick

    def _place(self, world: World, points_en_m: np.ndarray) -> None:
        self.world = world
        self.particles: list[pymunk.Body] = []
        moment = pymunk.moment_for_circle(self.MASS_KG, 0, self.RADIUS_M)
        drag = LinearDrag.of(world)
        for x, y in np.asarray(points_en_m, float).reshape(-1, 2):
            body = pymunk.Body(self.MASS_KG, moment)
            body.position = (float(x), float(y))
            shape = pymunk.Circle(body, self.RADIUS_M)
            shape.filter = OIL_FILTER
            shape.friction = 0.2
            world.space.add(body, shape)
            # m v̇ = (m / τ)(V_c − v): the particle relaxes to the current in τ.
            drag.add(body, self.MASS_KG / self.RELAX_S)
            self.particles.append(body)

    def positions_en_m(self) -> np.ndarray:
        return np.array([tuple(p.position) for p in self.particles]).reshape(-1, 2)


def sample_disc(centre_en_m: tuple[float, float], radius_m: float, count: int,
                rng: np.random.Generator) -> np.ndarray:
    """`count` points uniform over a disc (r = R √u makes the density even)."""
    u = rng.random((count, 2))
    r, a = radius_m * np.sqrt(u[:, 0]), 2 * math.pi * u[:, 1]
    return np.column_stack((centre_en_m[0] + r * np.cos(a), centre_en_m[1] + r * np.sin(a)))


def sample_polygon(polygon_en_m: list[tuple[float, float]], count: int,
                   rng: np.random.Generator) -> np.ndarray:
    """`count` points uniform over a polygon: uniform in its bounding box, the ones inside
    kept (rejection sampling), drawn in batches until there are enough."""
    poly = np.asarray(polygon_en_m, float)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    kept = np.zeros((0, 2))
    while len(kept) < count:
        trial = lo + (hi - lo) * rng.random((max(64, 2 * count), 2))
        kept = np.vstack((kept, trial[inside(trial, polygon_en_m)]))
    return kept[:count]


def inside(points: np.ndarray, polygon: list[tuple[float, float]]) -> np.ndarray:
    """Even-odd rule: which points lie inside the closed polygon."""
    poly = np.array(polygon)
    x, y = points[:, 0], points[:, 1]
    result = np.zeros(len(points), bool)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        result ^= crosses & (x < x_cross)
    return result
