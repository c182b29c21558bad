"""`corral bench --formation`: what booms and oil cost the simulator.

The SITL real-time factor (companions in the loop, speedup 0, `river`) of a ring of
boats whose booms are all out, round a spill of oil particles, against the same boats
without a world file. The ring test of issue 11 needs about 15 simulated minutes of
4 boats; at a factor F that is 900 / F seconds of wall time. On a shared machine the
wall-clock factor says as much about the neighbours as about the simulator, so the
factor by this process's CPU time is given beside it.
"""

from __future__ import annotations

import math

from autopilot_bridge.link import free_loopback_port, open_link
from companion.clock import perf_s, process_cpu_s
from companion.geo import LocalFrame
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl
from sim.world import DEFAULT_ORIGIN
from sim.world_file import BoatStart, Spill, WorldFile

HULL_LENGTH_M = 1.0


def ring_radius_m(boats: int, stern_to_bow_m: float) -> float:
    """The radius on which boats heading anticlockwise round the circle lie
    `stern_to_bow_m` from one's stern to the next one's bow.

    Two neighbours stand at ±φ = ±π/N either side of their bisector. Along the chord,
    boat k is at −R sin φ and its stern half a hull h further along its tangent, which
    is cos φ of it; boat k + 1's bow likewise from the other end. Across the chord the
    two are mirror images. So d = 2 (R sin φ − h cos φ), and R = (d/2 + h cos φ) / sin φ.
    """
    half = HULL_LENGTH_M / 2
    s, c = math.sin(math.pi / boats), math.cos(math.pi / boats)
    return (stern_to_bow_m / 2 + half * c) / s


def ring_world(boats: int, boom_m: float, particles: int, fill: float = 0.8,
               section_m: float = 0.5) -> WorldFile:
    """Boats on a circle round a spill at the origin, each heading anticlockwise so that
    boat k's stern reel is `fill` × `boom_m` from boat k + 1's bow (where k's boom goes)."""
    radius_m = ring_radius_m(boats, fill * boom_m)
    frame = LocalFrame(*DEFAULT_ORIGIN)
    starts = []
    for k in range(boats):
        a = 2 * math.pi * k / boats  # bearing from the centre
        lat, lon = frame.to_lat_lon(radius_m * math.cos(a), radius_m * math.sin(a))
        starts.append(BoatStart(lat, lon, math.degrees(a - math.pi / 2) % 360.0, boom_m))
    spill = Spill.circle(*DEFAULT_ORIGIN, 0.4 * radius_m, particles) if particles else None
    return WorldFile(*DEFAULT_ORIGIN, tuple(starts), spill, section_m).checked()


def real_time_factor(boats: int, sim_s: float, world: WorldFile | None,
                     scenario: str = "river") -> tuple[float, float]:
    """Simulated seconds per wall second and per CPU second of this process; with
    `world`, every boom latched and out."""
    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    sitl = Sitl(boats, [link], seed=1, speedup=0.0, scenario=SCENARIOS[scenario],
                world_file=world)
    try:
        if sitl.formation is not None:
            for k in range(boats):
                sitl.formation.latch((k + 1) % boats, k, deployed=True)
        start, cpu = perf_s(), process_cpu_s()
        sitl.run(sim_s)
        return sim_s / (perf_s() - start), sim_s / (process_cpu_s() - cpu)
    finally:
        sitl.close()


def run(sim_s: float, boats: int = 4, boom_m: float = 10.0,
        particle_counts: tuple[int, ...] = (0, 200, 500)) -> None:
    print("| row | real-time factor (wall) | by CPU time | CPU s per 15 sim min |")
    print("|---|---|---|---|")
    rows = [(f"{boats} boats, no world file", None)]
    rows += [(f"{boats} boats, {boats} × {boom_m:g} m booms out, {n} oil particles",
              ring_world(boats, boom_m, n)) for n in particle_counts]
    rows.append((f"the same, {max(particle_counts)} particles, 1 m sections",
                 ring_world(boats, boom_m, max(particle_counts), section_m=1.0)))
    for label, world in rows:
        wall, cpu = real_time_factor(boats, sim_s, world)
        print(f"| SITL, river, {label} | {wall:.1f}× | {cpu:.1f}× | {900.0 / cpu:.0f} |",
              flush=True)
