"""The companion flying the simulated boat, judged by the simulator's ground truth."""

from __future__ import annotations

import math

import pytest

from companion.autopilot import Autopilot
from companion.loop_rates import LOOP_RATES, Schedule
from companion.modes import Mode
from mission.items import MissionType
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.environment import EnvironmentSpec
from sim.scenarios import SCENARIOS
from sim.sensors import SensorSpec
from sim.world import SimBoards, SimBoat, World, WorldSpec
from tests.sitl.missions import lawnmower

RTK_GPS = SensorSpec(gps_sigma_m=0.05, gps_white_m=0.02)  # centimetre-class, to judge steering


class AtSea:
    """One boat in a world, its autopilot stepped in lock-step at full speed."""

    def __init__(self, environment: EnvironmentSpec, seed: int,
                 sensors: SensorSpec = SensorSpec()) -> None:
        self.world = World(WorldSpec(environment=environment), seed=seed)
        self.boat: SimBoat = self.world.add_boat(0.0, 0.0, 0.0, sensors=sensors)
        self.ap = Autopilot(ParamStore(all_params(), None), SimBoards(self.boat),
                            self.world.clock, MissionStore(None))

    def run(self, duration_s: float) -> None:
        end = self.world.time_s + duration_s
        while self.world.time_s < end - 1e-9:
            self.world.step()
            self.ap.step()

    def true_ne_m(self) -> tuple[float, float]:
        return self.boat.north_east_m

    def true_surge_m_s(self) -> float:
        return self.boat.hull.to_body(*self.boat.hull.body.velocity)[0]

    def true_distance_m(self, lat_deg: float, lon_deg: float) -> float:
        n, e = self.world.frame.to_ne_m(lat_deg, lon_deg)
        return math.dist((n, e), self.true_ne_m())


@pytest.mark.parametrize("scenario", ["calm", "lake", "river", "choppy"])
def test_flies_a_survey_and_keeps_station_at_the_end(scenario: str) -> None:
    sea = AtSea(SCENARIOS[scenario].environment, seed=2)
    ap = sea.ap
    plan = lawnmower(16)
    ap.missions.replace(MissionType.MISSION, plan)
    ap.mission_replaced(MissionType.MISSION)
    sea.run(3.0)
    assert ap.arm().accepted and ap.start_mission().accepted
    while not ap.executor.finished and sea.world.time_s < 300.0:
        sea.run(5.0)
    assert ap.executor.finished, f"stuck at item {ap.executor.current}"
    last = plan[-1]
    worst = 0.0
    for _ in range(60):  # a minute on station, in the current and the wind
        sea.run(1.0)
        worst = max(worst, sea.true_distance_m(last.lat_deg, last.lon_deg))
    # The GPS's wandering error (σ 1.5 m per axis) is in what she holds; the loop adds
    # less than LOIT_RADIUS to it.
    gps_error_m = float(math.hypot(*sea.boat.gps.error_ne_m))
    assert worst < gps_error_m + 2.0 + ap.params.get("LOIT_RADIUS")


def test_never_backs_the_thrusters_while_moving_astern_in_ten_minutes_of_river_loiter() -> None:
    """River current (0.3 m/s, varying), gusting wind and the river's waves (H_s 0.08 m).

    The brake needs the surge now, not at the last fix: the accelerometer, levelled
    by the gyro's pitch, carries it between the 2 Hz fixes and over their 0.15 s
    latency, and the brake only acts while the surge is more than 2 σ ahead.
    Measured, braking ticks / those with the true surge astern, seeds 0-4: waves on
    515/0, 2700/0, 825/0, 420/0, 3150/0; waves off 380/0, 1655/0, 710/0, 1495/0, 1510/0.
    Estimated minus true surge: 0.03 m/s rms, 0.14 m/s at worst. (Constant
    velocity from the last fix: waves on 1365/127, 3780/129, 1290/87, 975/26,
    3765/105; waves off 235/0, 2370/17, 1295/12, 2010/25, 3020/17.)
    """
    sea = AtSea(SCENARIOS["river"].environment, seed=1)
    ap = sea.ap
    sea.run(3.0)
    assert ap.arm().accepted and ap.set_mode(Mode.MANUAL).accepted
    for _ in range(100):  # 10 s full ahead, so LOITER starts with way on to brake
        ap.manual_control(1.0, 0.0)
        sea.run(0.1)
    assert sea.true_surge_m_s() > 0.5
    assert ap.set_mode(Mode.LOITER).accepted
    braking = braking_astern = 0
    end = sea.world.time_s + 600.0
    while sea.world.time_s < end:
        sea.world.step()
        ap.step()
        left, right = ap.thrust
        if left + right < 0:  # net astern thrust on a boat keeping station: braking
            braking += 1
            braking_astern += sea.true_surge_m_s() < 0
    assert braking > 0
    assert braking_astern == 0


def test_holds_a_straight_leg_across_a_river_current() -> None:
    """60 m due north with 0.3 m/s setting east: the track stays on the line."""
    sea = AtSea(EnvironmentSpec(current_speed_m_s=0.3, current_toward_rad=math.pi / 2), seed=1,
                sensors=RTK_GPS)
    ap = sea.ap
    sea.run(3.0)
    lat, lon = sea.world.frame.to_lat_lon(60.0, 0.0)
    assert ap.arm().accepted and ap.go_to(lat, lon).accepted
    off_track = []
    while sea.world.time_s < 150.0 and sea.true_distance_m(lat, lon) > 3.0:
        sea.run(0.5)
        north, east = sea.true_ne_m()
        if 15.0 < north < 55.0:  # past the turn onto the line, before the way-point
            off_track.append(abs(east))
    assert sea.true_distance_m(lat, lon) <= 3.0
    # Heading for the way-point the whole way (pure pursuit, the old code) swings 7.3 m
    # downstream on this leg; ILOS keeps within 0.3 m.
    assert max(off_track) < 0.6


def test_manual_control_sent_before_entering_manual_is_not_applied() -> None:
    sea = AtSea(SCENARIOS["calm"].environment, seed=0)
    ap = sea.ap
    sea.run(3.0)
    assert ap.arm().accepted and ap.set_mode(Mode.HOLD).accepted
    ap.manual_control(1.0, 0.0)  # while in HOLD: not for MANUAL
    sea.run(0.3)
    assert ap.set_mode(Mode.MANUAL).accepted
    sea.run(0.5)
    assert ap.thrust == (0.0, 0.0)
    assert abs(sea.true_surge_m_s()) < 0.01
    ap.manual_control(1.0, 0.0)
    sea.run(0.5)
    assert ap.thrust == (1.0, 1.0) and sea.true_surge_m_s() > 0.1


def test_a_runtime_scheduling_the_loop_tasks_flies_the_boat() -> None:
    sea = AtSea(SCENARIOS["lake"].environment, seed=3, sensors=RTK_GPS)
    ap = sea.ap
    tasks = ap.loop_tasks()
    assert {rate for rate, _ in tasks} == set(LOOP_RATES)
    schedule = Schedule(tuple(rate for rate, _ in tasks))

    def run(duration_s: float) -> None:
        end = sea.world.time_s + duration_s
        while sea.world.time_s < end - 1e-9:
            sea.world.step()
            for rate, task in tasks:
                if schedule.due(rate.name, sea.world.time_s):
                    task()

    run(3.0)
    lat, lon = sea.world.frame.to_lat_lon(10.0, 10.0)
    assert ap.arm().accepted and ap.go_to(lat, lon).accepted
    run(60.0)
    assert sea.true_distance_m(lat, lon) < ap.params.get("WP_RADIUS") + 0.5
