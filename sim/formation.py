"""A formation's booms in the water: a reel at every boat's stern, a latch at its bow.

The rule is the chain contract's (`chain-contract.md`): when a docking boat D's bow
touches a target T, T's boom is latched to D's bow if T's reel is still full, else D's
own boom to T's bow. The boom then pays out of its reel as the two separate
(`sim.fleet.Boom`), and holds them once fully out. There is no unlatching in v1.

What the simulator counts as a docking contact (decided here; the contract is silent):

* **Bow-first.** The contact point, in the docker's body frame, lies at least
  `BOW_ZONE` of the hull's length forward of its centre: in the forward quarter, the
  pointed bow (`Hull.outline` tapers from 0.6 of the half-length) and its shoulders,
  where a latch would sit. (A boat that comes in 50° off its target's axis meets it
  flat along the taper, first at the shoulder.) A touch elsewhere (side to side, stern
  to stern) is a bump. When both bows are at the contact (bow to bow), the docker is
  the boat closing faster along the line between them: the one driving in, not the one
  holding station.
* **Gently.** The latch is refused above `MAX_CLOSING_M_S` of closing speed: the DOCK
  mode's contacts close at 0.2-0.6 m/s (`docs/docking.md`), and a hull arriving near
  its top speed (1.1 m/s) carries 10 J into the latch; that is a collision, and a real
  latch of this size bounces off it. The boats must part and touch again.
* **One boom per reel, one per bow.** The boom that would be used must still be on its
  reel and the bow that would take it free, or the latch is refused and says why.
* **No short rings.** With more than two boats in the world, two boats already joined by
  a boom do not latch again (a docker that bumps its partner as it backs off would
  otherwise close a two-boat ring); with exactly two, the second contact closes theirs.

Refusals are kept with their reason (`Formation.latches`) and recorded; the vehicles
see every contact through their contact switch as before (`sim.sitl.ContactSwitch`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.containment import boom_lines, fraction_inside, ring_order, ring_polygon
from sim.fleet import (
    Boom,
    Contact,
    ContactSensor,
    OilSlick,
    bow_anchor,
    sample_disc,
    sample_polygon,
    stern_anchor,
)
from sim.world import World
from sim.world_file import BoatStart, WorldFile

BOW_ZONE = 0.25
"""A contact at least this share of the hull's length forward of the docker's centre is
on its bow: the forward quarter (0.25 m on the 1 m hull)."""
MAX_CLOSING_M_S = 1.0
"""Fastest closing speed a latch takes (m/s)."""
RELEASE_INSIDE = 0.95
"""Share of the oil's places the closed ring must wall in before oil laid "ring_closed"
goes in: the issue's 95 %, so what is measured afterwards is whether the ring holds it."""
RELEASE_CHECK_S = 1.0  # how often (simulated s) a closed ring is checked for that


def start_pose(world: World, boat: BoatStart) -> tuple[float, float, float]:
    """Where a world file starts a boat: north, east (m) in the world's frame, heading."""
    north, east = world.frame.to_ne_m(boat.lat_deg, boat.lon_deg)
    return north, east, math.radians(boat.heading_deg)


@dataclass(frozen=True)
class Latch:
    """One docking contact and what the latch made of it."""

    time_s: float
    docker: int
    """Boat index (system id − 1) whose bow made the contact; −1 if neither bow did."""
    target: int
    giver: int | None
    """Whose stern reel the boom came from, and whose bow took it; None when refused."""
    receiver: int | None
    closing_speed_m_s: float
    refused: str = ""
    """Why no boom was made; empty when one was."""


class Formation:
    """Every boat's reel and bow latch, the booms they made, and the oil in the water."""

    def __init__(self, world: World, contacts: ContactSensor,
                 boom_lengths_m: Sequence[float], section_m: float = 0.5) -> None:
        if len(boom_lengths_m) != len(world.boats):
            raise ValueError(f"{len(boom_lengths_m)} boom lengths for {len(world.boats)} boats")
        self.world = world
        self.contacts = contacts
        self.boom_lengths_m = list(boom_lengths_m)
        self.section_m = section_m
        self.booms: list[Boom] = []
        """In the order they were latched."""
        self.latches: list[Latch] = []
        self.oil: OilSlick | None = None
        self._oil_at_closing: np.ndarray | None = None
        self._next_release_check_s = 0.0
        self.spill_en_m: list[tuple[float, float]] | None = None
        self._reel_full = [True] * len(world.boats)
        self._bow_free = [True] * len(world.boats)
        self._events_seen = len(contacts.events)
        world.on_substep(after=self._latch_new_contacts)

    @classmethod
    def from_file(cls, world: World, contacts: ContactSensor, spec: WorldFile,
                  rng: np.random.Generator) -> Formation:
        """The world file's reels and spill, in a world whose boats it already placed."""
        formation = cls(world, contacts, [b.boom_length_m for b in spec.boats],
                        spec.boom_section_m)
        if spec.spill is not None:
            polygon = spec.spill.polygon_en_m(world.frame)
            formation.spill_en_m = polygon
            s = spec.spill
            if s.centre_lat_lon_deg is not None and s.radius_m is not None:
                north, east = world.frame.to_ne_m(*s.centre_lat_lon_deg)
                points = sample_disc((east, north), s.radius_m, s.particles, rng)
            else:
                points = sample_polygon(polygon, s.particles, rng)
            if s.release == "ring_closed":
                formation.release_oil_when_closed(points)
            else:
                formation.oil = OilSlick.at(world, points)
        return formation

    def release_oil_when_closed(self, points_en_m: np.ndarray) -> None:
        """Put the oil in the water only once the closed ring of booms walls in
        `RELEASE_INSIDE` of the places it goes (the world file's `"release":
        "ring_closed"`): in a current faster than the chain forms (the river's 0.3 m/s
        carries oil 18 m a minute), oil there from the start is gone long before the last
        boom latches, and what is measured then is the race, not whether the ring holds.
        Not at the latch that closes it, nor when the last boom is out: the two boats that
        close it meet inside the ring they will make, and until they are back on station
        the booms on their bows run across the middle (river, seeds 11 and 3: 29 % and
        98 % of the oil laid then lay in a pocket open to the river). A ring that never
        walls in the spill's water gets no oil, and the containment is not measured."""
        self._oil_at_closing = np.asarray(points_en_m, float).reshape(-1, 2)

    def _release_oil_if_formed(self, now_too: bool = False) -> None:
        """Checked at most every RELEASE_CHECK_S (every sub-step calls it), and on each
        latch (`now_too`)."""
        if self._oil_at_closing is None or len(self.booms) < 2:
            return
        now = self.world.time_s
        if now < self._next_release_check_s and not now_too:
            return
        self._next_release_check_s = now + RELEASE_CHECK_S
        lines = boom_lines(self.booms)
        if ring_order(lines) and fraction_inside(ring_polygon(lines),
                                                 self._oil_at_closing) >= RELEASE_INSIDE:
            self.oil = OilSlick.at(self.world, self._oil_at_closing)
            self._oil_at_closing = None

    # ------------------------------------------------------------------ the latch
    def reel_full(self, boat: int) -> bool:
        return self._reel_full[boat]

    def bow_free(self, boat: int) -> bool:
        return self._bow_free[boat]

    def latch(self, docker: int, target: int, closing_speed_m_s: float = 0.0,
              deployed: bool = False) -> Latch:
        """The contract's rule for D = `docker` touching T = `target` bow-first: the boom
        that joins them, or the reason there is none. Contacts call it; a scripted world
        (a test, the bench) may call it directly, and lay the whole boom out at once
        (`deployed`)."""
        def refuse(why: str) -> Latch:
            return self._log(Latch(self.world.time_s, docker, target, None, None,
                                   closing_speed_m_s, why))

        if closing_speed_m_s > MAX_CLOSING_M_S:
            return refuse(f"closing at {closing_speed_m_s:.2f} m/s; a latch takes at most "
                          f"{MAX_CLOSING_M_S:g} m/s")
        if len(self.world.boats) > 2 and any({b.a.index, b.b.index} == {docker, target}
                                             for b in self.booms):
            return refuse("already joined by a boom")
        if self._reel_full[target]:
            giver, receiver = target, docker
        elif self._reel_full[docker]:
            giver, receiver = docker, target
        else:
            return refuse("both reels are empty")
        if not self._bow_free[receiver]:
            return refuse(f"boat {receiver + 1}'s bow already holds a boom")
        boats = self.world.boats
        a, b = boats[giver], boats[receiver]
        gap_m = math.dist(a.hull.body.local_to_world(stern_anchor(a)),
                          b.hull.body.local_to_world(bow_anchor(b)))
        # Enough sections off the reel at once to span the gap, the rest as they part.
        boom = Boom(self.world, a, b, self.boom_lengths_m[giver], self.section_m,
                    deployed=deployed, initial_sections=math.ceil(gap_m / self.section_m))
        self.booms.append(boom)
        self._reel_full[giver] = False
        self._bow_free[receiver] = False
        self._release_oil_if_formed(now_too=True)
        return self._log(Latch(self.world.time_s, docker, target, giver, receiver,
                               closing_speed_m_s))

    def _log(self, latch: Latch) -> Latch:
        self.latches.append(latch)
        return latch

    def _latch_new_contacts(self, dt_s: float) -> None:
        self._release_oil_if_formed()
        events = self.contacts.events
        if len(events) == self._events_seen:
            return
        new, self._events_seen = events[self._events_seen:], len(events)
        for contact in new:
            docker = self.docker_of(contact)
            i, j = contact.boats
            if docker is None:
                self._log(Latch(contact.time_s, -1, -1, None, None, contact.closing_speed_m_s,
                                f"not bow-first: boats {i + 1} and {j + 1} touched "
                                f"away from either bow"))
                continue
            self.latch(docker, j if docker == i else i, contact.closing_speed_m_s)

    def docker_of(self, contact: Contact) -> int | None:
        """Which boat's bow made the contact (see the module's docstring), or None."""
        i, j = contact.boats
        hulls = self.world.boats[i].hull, self.world.boats[j].hull
        px, py = contact.point_en_m
        bow = []
        for h in hulls:
            p = h.body.position
            bow.append(h.to_body(px - p.x, py - p.y)[0] >= BOW_ZONE * h.spec.length_m)
        if bow[0] and bow[1]:
            # Bow to bow: the docker closes faster along the line between their centres.
            p0, p1 = hulls[0].body.position, hulls[1].body.position
            d = p1 - p0
            unit = d / d.length if d.length > 0 else d
            toward = (hulls[0].body.velocity.dot(unit), -hulls[1].body.velocity.dot(unit))
            return i if toward[0] >= toward[1] else j
        if bow[0]:
            return i
        if bow[1]:
            return j
        return None
