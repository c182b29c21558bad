"""Station keeping against a steady external pull (a boom's drag), judged by ground truth.

Issue 11 saw the ring's boats sit metres downstream of their stations. These tests pin
down what the LOITER law itself does with a steady pull, apart from the GPS: both use a
centimetre-class receiver, so the ground truth's distance from the point is the control
law's error, not the navigation's. (With the standard receiver, σ 1.5 m correlated over
a minute and drawn independently for each boat, the same runs are off by 1.5-4.5 m, and
the ring's stations, each taken from its own receiver, no longer agree: see the ring test.)
"""

from __future__ import annotations

import math

import numpy as np

from companion.autopilot import Autopilot
from companion.modes import Mode
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.fleet import ContactSensor, bow_anchor, stern_anchor
from sim.formation import Formation
from sim.scenarios import SCENARIOS
from sim.sensors import SensorSpec
from sim.world import SimBoards, World, WorldSpec

RTK_GPS = SensorSpec(gps_sigma_m=0.05, gps_white_m=0.02, gps_outage_rate_per_h=0.0)
RIVER = WorldSpec(environment=SCENARIOS["river"].environment)  # 0.3 m/s toward east


def autopilots(world: World) -> list[Autopilot]:
    return [Autopilot(ParamStore(all_params(), None), SimBoards(b), world.clock,
                      MissionStore(None)) for b in world.boats]


def run(world: World, aps: list[Autopilot], seconds: float) -> None:
    for _ in range(round(seconds / world.spec.dt_s)):
        world.step()
        for ap in aps:
            ap.step()


def test_a_loitering_boat_pulled_ten_newtons_downstream_holds_within_a_metre() -> None:
    """10 N east on the hull every sub-step, on top of the river: about what two 10 m
    booms' ends put on a boat in the ring (Boom.DRAG_N_S_M 3 N s/m² × 10 m × 0.3 m/s =
    9 N a boom, half at each end). By hand: the hull's drag in the current is
    6 × 0.3 + 14 × 0.3² = 3.1 N (HullSpec surge_lin, surge_quad), so she must push about
    13 N of the 2 × 12 N she has ahead, a demand of √(13/24) ≈ 0.74 (thrust goes as the
    square); the wind, from astern of her, helps a little. Measured (seed 4, 2 min after
    1 min settling): 0.50 m mean, 0.92 m p95 from the point, mean demand 0.65; 0.33 and
    0.55 m without the pull. The limit: 1.0 m mean, 1.5 m p95 (LOIT_RADIUS 1 m, and the
    law's dead band of 0.3 m where she keeps her heading). The law runs out of thrust
    near 20 N (5.2 m off, demand 0.98), not before."""
    w = World(RIVER, seed=4)
    boat = w.add_boat(0.0, 0.0, 0.0, sensors=RTK_GPS)
    body = boat.hull.body
    pull_en_n = (10.0, 0.0)
    w.on_substep(before=lambda _dt: body.apply_force_at_world_point(pull_en_n, body.position))
    aps = autopilots(w)
    run(w, aps, 3.0)
    (ap,) = aps
    assert ap.arm().accepted and ap.set_mode(Mode.LOITER).accepted
    point = np.array(boat.north_east_m)
    run(w, aps, 60.0)
    off_m, demand = [], []
    for _ in range(240):
        run(w, aps, 0.5)
        off_m.append(float(np.linalg.norm(np.array(boat.north_east_m) - point)))
        demand.append(sum(ap.thrust) / 2)
    # She is working against the pull (0.12 without it), not riding it out.
    assert np.mean(demand) > 0.5, np.mean(demand)
    assert np.mean(off_m) < 1.0 and np.percentile(off_m, 95) < 1.5, (
        np.mean(off_m), np.percentile(off_m, 95))


def test_a_ring_of_four_loitering_on_agreeing_positions_holds_its_booms_slack() -> None:
    """Four boats facing upstream on a 6.5 m square, joined stern to bow by four deployed
    10 m booms (as `corral demo` rings them), each in LOITER where it was. With positions
    that agree (RTK), measured over 2 min (seed 11): 0.39-0.43 m mean from the points,
    p95 at most 1.06 m, no boom's ends more than 8.2 m apart, the upstream pair at a
    demand of 0.55-0.60. With the standard receiver instead (independent σ 1.5 m errors),
    the same run has the south boom taut (ends 9.8 m apart 80 % of the time): its
    downstream boat is held at the wrong heading by the boom's moment at its stern
    (0.5 m × the tension beats the 0.2 m × 20 N of differential thrust), its upstream
    boat pulls both at full thrust, 4.9 m off its point. The law holds station; stations
    from disagreeing receivers put the booms in a tug of war."""
    w = World(RIVER, seed=11)
    h = 3.25
    for north, east in ((h, -h), (h, h), (-h, h), (-h, -h)):  # NW NE SE SW
        w.add_boat(north, east, 1.5 * math.pi, sensors=RTK_GPS)  # facing west
    formation = Formation(w, ContactSensor(w), [10.0] * 4)
    for docker, target in ((1, 0), (2, 1), (3, 2), (0, 3)):
        assert formation.latch(docker, target, deployed=True).refused == ""
    aps = autopilots(w)
    run(w, aps, 3.0)
    for ap in aps:
        assert ap.arm().accepted and ap.set_mode(Mode.LOITER).accepted
    points = [np.array(b.north_east_m) for b in w.boats]
    run(w, aps, 60.0)
    off_m: list[list[float]] = [[] for _ in w.boats]
    gap_m: list[float] = []
    for _ in range(120):
        run(w, aps, 1.0)
        for k, b in enumerate(w.boats):
            off_m[k].append(float(np.linalg.norm(np.array(b.north_east_m) - points[k])))
        gap_m += [math.dist(bm.a.hull.body.local_to_world(stern_anchor(bm.a)),
                            bm.b.hull.body.local_to_world(bow_anchor(bm.b)))
                  for bm in formation.booms]
    assert max(gap_m) < 9.5  # slack: no boom is pulling one boat against another
    for e in off_m:
        assert np.mean(e) < 0.8 and np.percentile(e, 95) < 1.6, (
            np.mean(e), np.percentile(e, 95))
