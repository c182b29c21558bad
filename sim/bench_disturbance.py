"""`corral bench --disturbance`: the compensator (Alg. 2) on against off, same seeds.

In-process: one boat in a `World`, its `Autopilot` stepped in lock-step, judged by the
simulator's ground truth (no MAVLink in the way, so a 10-minute run takes seconds).

* way-point leg: 60 m due north across the river's current (0.3 m/s setting east,
  gusting wind, waves), RMS of the true cross-track error between 10 and 55 m along,
  measured from the leg the boat was given: GUIDED's go-to starts the line where she
  is when it is commanded (`companion.target_loops`), and by then the current has set
  her about a metre east of the origin. (Until this was fixed the figure was taken
  from the line through the origin, and that metre of slant, not her tracking, was
  most of it: 0.34 m RMS against 0.16 m from her own leg, RTK GPS, seeds 0-3.);
* station keeping: LOITER for `KEEP_S` in the river; p95 of the true distance from the
  loiter point. Run with the standard GPS (σ 1.5 m, correlated over a minute: the boat
  holds the GPS's idea of the point, so its error bounds the figure) and with an RTK-class
  GPS, and with a perfect position (what the loop itself does); beside them the p95 of
  the navigation's own position error in the same run (the GPS's bound);
* the filter's step time per IMU sample (median over 30 s of samples), beside filterpy's
  own bare predict + update on the same 15 states, measured in the same run.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

import numpy as np

from companion.autopilot import Autopilot
from companion.clock import perf_s
from companion.modes import Mode
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.scenarios import SCENARIOS
from sim.sensors import SensorSpec
from sim.world import SimBoards, World, WorldSpec

RTK_GPS = SensorSpec(gps_sigma_m=0.05, gps_white_m=0.02)
PERFECT_GPS = SensorSpec(gps_sigma_m=0.0, gps_white_m=0.0, gps_speed_sigma_m_s=0.0,
                         gps_outage_rate_per_h=0.0)
"""The position and velocity without error (latency and rate as the standard GPS's)."""
LEG_M = 60.0
KEEP_S = 600.0


@dataclass
class Run:
    world: World
    ap: Autopilot

    @staticmethod
    def start(seed: int, compensate: bool, sensors: SensorSpec = SensorSpec(),
              scenario: str = "river") -> Run:
        world = World(WorldSpec(environment=SCENARIOS[scenario].environment), seed=seed)
        boat = world.add_boat(0.0, 0.0, 0.0, sensors=sensors)
        ap = Autopilot(ParamStore(all_params(), None), SimBoards(boat), world.clock,
                       MissionStore(None))
        ap.params.set("DIST_ENABLE", int(compensate))
        run = Run(world, ap)
        run.advance(4.0)  # Eq. 4's samples at rest, a GPS fix and home
        return run

    def advance(self, duration_s: float) -> None:
        end = self.world.time_s + duration_s
        while self.world.time_s < end - 1e-9:
            self.world.step()
            self.ap.step()


def cross_track_m(start_ne_m: tuple[float, float], end_ne_m: tuple[float, float],
                  point_ne_m: tuple[float, float]) -> float:
    """Signed distance of a point from the line start → end (m, + to its right)."""
    d_n, d_e = end_ne_m[0] - start_ne_m[0], end_ne_m[1] - start_ne_m[1]
    p_n, p_e = point_ne_m[0] - start_ne_m[0], point_ne_m[1] - start_ne_m[1]
    return (p_e * d_n - p_n * d_e) / math.hypot(d_n, d_e)


def leg_cross_track_rms_m(seed: int, compensate: bool,
                          sensors: SensorSpec = SensorSpec()) -> float:
    run = Run.start(seed, compensate, sensors)
    lat, lon = run.world.frame.to_lat_lon(LEG_M, 0.0)
    if not (run.ap.arm().accepted and run.ap.go_to(lat, lon).accepted):
        raise RuntimeError("the boat would not start the leg")
    boat = run.world.boats[0]
    start = boat.north_east_m  # where the leg begins (see the module's notes)
    off: list[float] = []
    while run.world.time_s < 150.0:
        run.advance(0.1)
        north, east = boat.north_east_m
        if 10.0 < north < LEG_M - 5.0:
            off.append(cross_track_m(start, (LEG_M, 0.0), (north, east)))
        if north >= LEG_M - 5.0:
            break
    return math.sqrt(sum(e * e for e in off) / max(1, len(off)))


def keep_station_p95_m(seed: int, compensate: bool, sensors: SensorSpec = SensorSpec(),
                       duration_s: float = KEEP_S) -> float:
    return keep_station(seed, compensate, sensors, duration_s)[0]


def keep_station(seed: int, compensate: bool, sensors: SensorSpec = SensorSpec(),
                 duration_s: float = KEEP_S) -> tuple[float, float]:
    """p95 of the true distance from the loiter point, and p95 of the navigation's
    position error over the same run (m)."""
    run = Run.start(seed, compensate, sensors)
    if not (run.ap.arm().accepted and run.ap.set_mode(Mode.LOITER).accepted):
        raise RuntimeError("the boat would not keep station")
    target = run.ap.modes.loop.target  # type: ignore[union-attr]
    point = run.world.frame.to_ne_m(target.lat_deg, target.lon_deg)  # where LOITER holds
    boat = run.world.boats[0]
    radii: list[float] = []
    nav_errors: list[float] = []
    end = run.world.time_s + duration_s
    while run.world.time_s < end - 1e-9:
        run.advance(0.5)
        radii.append(math.dist(boat.north_east_m, point))
        if run.ap.nav.has_position(run.world.time_s):
            believed = run.world.frame.to_ne_m(*run.ap.nav.position())
            nav_errors.append(math.dist(boat.north_east_m, believed))
    return float(np.percentile(radii, 95)), float(np.percentile(nav_errors or [math.nan], 95))


def filter_step_us(seed: int = 1, samples: int = 3000) -> tuple[float, float]:
    """Median time of one `DisturbanceEstimator.imu` call (one IMU sample, 100 Hz): in the
    loop, between world steps, and replayed back to back from what the loop saw (warm
    caches, as filterpy's bare figure is measured)."""
    from companion.disturbance import DisturbanceEstimator

    run = Run.start(seed, True)
    ap = run.ap
    times = []
    est = ap.disturbance
    seen: list[tuple[object, ...]] = []
    for _ in range(samples):
        run.world.step()
        frame = ap.boards.read()
        ap.nav.update(frame)
        for sample in frame.imu:
            heading = ap.nav.heading_at(sample.time_s)
            t0 = perf_s()
            est.imu(sample, ap.thrust, heading)
            times.append(perf_s() - t0)
            seen.append((sample, ap.thrust, heading))
        for fix in frame.gps:
            est.gps(fix)
    replay = DisturbanceEstimator(ap.params)
    warm = []
    for sample, thrust, heading in seen:
        t0 = perf_s()
        replay.imu(sample, thrust, heading)  # type: ignore[arg-type]
        warm.append(perf_s() - t0)
    return statistics.median(times) * 1e6, statistics.median(warm[500:]) * 1e6


def bare_filterpy_step_us(steps: int = 3000) -> float:
    """Median of filterpy's own predict + update on the same 15 states and 6 readings,
    nothing around it: the yardstick for `filter_step_us` on a machine as loaded."""
    from companion.imu_filter import ImuKalman, ImuNoise

    kf = ImuKalman(ImuNoise(0.05, 0.0035, 0.02, 3.0, 0.005, 2.0, 0.3, 0.0002))
    kf._set_period(0.01)
    u, y = np.zeros(3), np.zeros(6)
    times = []
    for _ in range(steps):
        t0 = perf_s()
        kf.kf.predict(u=u)
        kf.kf.update(y)
        times.append(perf_s() - t0)
    return statistics.median(times) * 1e6


def run(runs: int, keep_s: float = KEEP_S) -> None:
    rows = []
    for label, sensors in (("GPS σ 1.5 m", SensorSpec()), ("RTK GPS", RTK_GPS)):
        legs = {c: [leg_cross_track_rms_m(s, c, sensors) for s in range(runs)]
                for c in (True, False)}
        rows.append((f"RMS cross-track, {LEG_M:.0f} m leg across the river, {label} (m)",
                     legs))
    for label, sensors in (("GPS σ 1.5 m", SensorSpec()), ("RTK GPS", RTK_GPS),
                           ("perfect position", PERFECT_GPS)):
        cells = {c: [keep_station(s, c, sensors, keep_s) for s in range(runs)]
                 for c in (True, False)}
        rows.append((f"p95 station-keeping radius, {keep_s / 60:g} min river, {label} (m)",
                     {c: [r for r, _ in v] for c, v in cells.items()}))
        rows.append((f"p95 of the navigation's position error in those runs, {label} (m)",
                     {c: [e for _, e in v] for c, v in cells.items()}))
    print(f"| row ({runs} seeds each, mean) | compensator on | off | ratio on/off |")
    print("|---|---|---|---|")
    for label, values in rows:
        on, off = statistics.mean(values[True]), statistics.mean(values[False])
        print(f"| {label} | {on:.3f} | {off:.3f} | {on / off:.2f}× |")
    in_loop_us, replayed_us = filter_step_us()
    print(f"| IMU filter step per sample, in the loop (median µs) | {in_loop_us:.1f} | — | — |")
    print(f"| IMU filter step per sample, replayed back to back (median µs) "
          f"| {replayed_us:.1f} | — | — |")
    print(f"| filterpy's bare 15-state predict + update (median µs) "
          f"| {bare_filterpy_step_us():.1f} | — | — |")
