"""Each failsafe in the one-boat runtime: the cause injected in the simulator, the action
within its timeout, the GCS told over UDP (a pymavlink client reads STATUSTEXT and
SYS_STATUS), and recovery. The boat's motion is judged by the simulator's truth.

The vehicle's link clock is the simulated clock here, so every timing (the GCS
failsafe's included) runs in lock-step and the tests run at full speed.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from pymavlink import mavutil

from autopilot_bridge.link import open_link
from autopilot_bridge.router import Router
from companion.boards import SensorFrame
from companion.clock import WallClock
from companion.loop_rates import FAILSAFE
from companion.modes import Mode
from companion.runtime import Boat, Runner, build_boat
from mission.items import MissionType
from sim.sensors import SensorSpec
from sim.world import SimBoards, SimBoat, World
from tests.sitl.sim_process import free_udp_port
from tests.unit.test_fence import ORIGIN, fence_item, square

M = mavutil.mavlink
REACTIONS_S: dict[str, float] = {}
"""Cause → action, per failsafe, printed by the tests (`pytest -s`) for the note."""


class SilenceableBoards(SimBoards):
    """The simulator's boards, where a sensor can be made to go silent (a cut cable)."""

    def __init__(self, boat: SimBoat) -> None:
        super().__init__(boat)
        self.silent: set[str] = set()

    def read(self) -> SensorFrame:
        frame = super().read()
        for sensor in self.silent:
            setattr(frame, sensor, [])
        return frame


class Scene:
    """One boat on the simulated water, her stack, a pymavlink GCS on UDP, and a log."""

    def __init__(self, seed: int = 1) -> None:
        self.world = World(seed=seed)
        port = free_udp_port()
        self.gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common",
                                              source_system=255, source_component=190)
        self.router = Router([open_link(f"udpout:127.0.0.1:{port}")], WallClock())
        self.sim = self.world.add_boat(0.0, 0.0, 0.0)
        # No outage but the ones a test injects.
        self.sim.gps.spec = dataclasses.replace(self.sim.gps.spec, gps_outage_rate_per_h=0.0)
        self.boards = SilenceableBoards(self.sim)
        self.stack: Boat = build_boat(self.boards, self.world.clock, self.router,
                                      self.world.clock, None, system_id=1)
        self.ap = self.stack.autopilot
        self.runner = Runner(self.router, [self.stack], self.world.clock, speedup=0.0,
                             plant=self.world, on_tick=self._tick)
        self.heartbeats = False
        self._next_heartbeat_s = 0.0
        self.last_heartbeat_s = -math.inf
        self.track: list[tuple[float, Mode, float, float, float]] = []
        """(t, mode, true north, true east, true speed) every tick."""
        self.thrust: list[tuple[float, tuple[float, float]]] = []
        self.heard: list = []

    def _tick(self) -> None:
        t = self.world.time_s
        truth = self.sim.truth(t)
        self.track.append((t, self.ap.mode, truth.north_m, truth.east_m,
                           math.hypot(*truth.vel_ne_m_s)))
        self.thrust.append((t, self.sim.hull.command))
        if self.heartbeats and t >= self._next_heartbeat_s:
            self.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat_s = t + 1.0
            self.last_heartbeat_s = t
        if self.world.step_count % 20 == 0:
            self.listen()

    def listen(self) -> None:
        while (msg := self.gcs.recv_match(blocking=False)) is not None:
            if msg.get_srcSystem() == 1:
                self.heard.append((self.world.time_s, msg))

    def run(self, duration_s: float) -> None:
        self.runner.run(duration_s)
        self.listen()

    def start_going_north(self, distance_m: float = 200.0) -> None:
        """Armed, in GUIDED, heading for a point `distance_m` north of the start."""
        self.run(5.0)
        assert self.ap.arm().accepted
        assert self.ap.go_to(*ORIGIN.to_lat_lon(distance_m, 0.0)).accepted
        self.run(15.0)
        assert self.track[-1][4] > 0.6  # under way

    def texts(self, since_s: float = 0.0) -> list[str]:
        return [m.text for t, m in self.heard if t >= since_s and m.get_type() == "STATUSTEXT"]

    def sys_status(self, since_s: float, until_s: float = math.inf) -> list:
        return [m for t, m in self.heard
                if since_s <= t <= until_s and m.get_type() == "SYS_STATUS"]

    def mode_change_after(self, since_s: float, mode: Mode) -> float:
        """The first time at or after `since_s` the boat was in `mode`."""
        return next(t for t, m, *_ in self.track if t >= since_s and m is mode)

    def thrusters_off_after(self, since_s: float) -> float:
        """The first time at or after `since_s` both thrusters were commanded to zero."""
        return next(t for t, cmd in self.thrust if t >= since_s and cmd == (0.0, 0.0))

    def truth_at(self, time_s: float) -> tuple[float, float, float]:
        _, _, n, e, v = next(row for row in self.track if row[0] >= time_s - 1e-9)
        return n, e, v

    def close(self) -> None:
        self.gcs.close()
        self.runner.close()


@pytest.fixture
def scene():  # type: ignore[no-untyped-def]
    s = Scene()
    yield s
    s.close()


def unhealthy(msg, bit: int) -> bool:  # type: ignore[no-untyped-def]
    return bool(msg.onboard_control_sensors_present & bit) and not \
        msg.onboard_control_sensors_health & bit


def reaction(name: str, seconds: float) -> None:
    REACTIONS_S[name] = seconds
    print(f"\nreaction time, {name}: {seconds:.2f} s")


# ---------------------------------------------------------------------------- GCS
def test_gcs_heartbeats_stop_and_she_returns_home_until_the_operator_takes_over(scene) -> None:  # type: ignore[no-untyped-def]
    scene.heartbeats = True
    scene.start_going_north()
    timeout_s = scene.ap.params.get("FS_GCS_TIMEOUT")
    assert scene.ap.mode is Mode.GUIDED and not scene.ap.failsafes.triggered
    stop_s = scene.world.time_s
    scene.heartbeats = False  # the radio drops
    scene.run(timeout_s + 10.0)
    rtl_s = scene.mode_change_after(stop_s, Mode.RTL)
    # From the last heartbeat sent: the timeout, the 10 Hz check, and at speed-up 0 the
    # links are served a few ticks late.
    last_s = scene.last_heartbeat_s
    assert timeout_s <= rtl_s - last_s <= timeout_s + FAILSAFE.period_s + 0.3
    reaction("GCS lost (last heartbeat -> RTL)", rtl_s - last_s)
    assert any(t.startswith("GCS failsafe: no heartbeat") for t in scene.texts(stop_s))
    assert "Mode RTL" in scene.texts(stop_s)
    lost = scene.sys_status(rtl_s + 1.0)
    assert lost and all(unhealthy(m, M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER) for m in lost)
    # By truth she turned for home: 10 s after RTL she is nearer home than when it began.
    n0, e0, _ = scene.truth_at(rtl_s)
    n1, e1, _ = scene.truth_at(rtl_s + 10.0)
    assert math.hypot(n1, e1) < math.hypot(n0, e0) - 3.0
    # The radio returns: cleared, said, healthy; she stays in RTL until told otherwise.
    back_s = scene.world.time_s
    scene.heartbeats = True
    scene.run(5.0)
    assert "GCS failsafe cleared" in scene.texts(back_s)
    assert scene.ap.mode is Mode.RTL and not scene.ap.failsafes.triggered
    assert not any(unhealthy(m, M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER)
                   for m in scene.sys_status(back_s + 3.0))
    # The operator takes her back to GUIDED over MAVLink (DO_SET_MODE, Rover's numbers).
    scene.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                    M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(Mode.GUIDED),
                                    0, 0, 0, 0, 0)
    scene.run(1.0)
    assert scene.ap.mode is Mode.GUIDED


def test_without_a_gcs_ever_heard_no_gcs_failsafe_fires(scene) -> None:  # type: ignore[no-untyped-def]
    scene.start_going_north()
    scene.run(scene.ap.params.get("FS_GCS_TIMEOUT") + 5.0)
    assert scene.ap.mode is Mode.GUIDED and scene.ap.failsafes.reason("GCS") is None
    assert not any(m.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
                   for m in scene.sys_status(0.0))


# ----------------------------------------------------------------------- position
def lose_every_satellite(sim: SimBoat) -> None:
    sim.gps.spec = dataclasses.replace(SensorSpec(), gps_outage_rate_per_h=1e9,
                                       gps_outage_mean_s=1e6)
    sim.gps.outage_left_s = 0.0


def satellites_back(sim: SimBoat) -> None:
    sim.gps.spec = dataclasses.replace(SensorSpec(), gps_outage_rate_per_h=0.0)
    sim.gps.outage_left_s = 0.0


def test_gps_outage_in_guided_stops_her_in_hold_and_telemetry_claims_no_position(scene) -> None:  # type: ignore[no-untyped-def]
    scene.start_going_north()
    timeout_s = scene.ap.params.get("FS_POS_TIMEOUT")
    cut_s = scene.world.time_s
    n_cut, e_cut, v_cut = scene.truth_at(cut_s)
    lose_every_satellite(scene.sim)
    scene.run(15.0)
    hold_s = scene.mode_change_after(cut_s, Mode.HOLD)
    # the first no-fix epoch within 0.5 s of the cut, then the timeout, then ≤ 0.1 s
    assert hold_s - cut_s <= 0.5 + timeout_s + FAILSAFE.period_s + 0.02
    reaction("GPS lost (satellites gone -> HOLD)", hold_s - cut_s)
    off_s = scene.thrusters_off_after(cut_s)
    assert off_s - cut_s <= 0.5 + 0.06  # the first no-fix epoch, then the next inner tick
    reaction("GPS lost (satellites gone -> thrusters zero)", off_s - cut_s)
    n, e, v = scene.truth_at(scene.world.time_s)
    drift_m = math.hypot(n - n_cut, e - e_cut)
    print(f"GPS lost at {v_cut:.2f} m/s: she went {drift_m:.1f} m further, "
          f"now {v:.2f} m/s (truth)")
    assert drift_m < 4.0 and v < 0.15
    texts = scene.texts(cut_s)
    assert any(t.startswith("GPS failsafe: no fix") for t in texts) and "Mode HOLD" in texts
    # The GCS is told the truth: no fix, no position, unhealthy GPS, a critical state.
    during = [m for t, m in scene.heard if t >= hold_s + 1.0]
    raw = [m for m in during if m.get_type() == "GPS_RAW_INT"]
    assert raw and all(m.fix_type <= M.GPS_FIX_TYPE_NO_FIX and m.lat == m.lon == 0 for m in raw)
    assert not [m for m in during if m.get_type() == "GLOBAL_POSITION_INT"]
    assert all(unhealthy(m, M.MAV_SYS_STATUS_SENSOR_GPS) for m in scene.sys_status(hold_s + 1.0))
    assert all(m.system_status == M.MAV_STATE_CRITICAL for m in during
               if m.get_type() == "HEARTBEAT")
    # Satellites return: cleared, said, position claimed again; HOLD until the operator.
    back_s = scene.world.time_s
    satellites_back(scene.sim)
    scene.run(4.0)
    assert "GPS failsafe cleared" in scene.texts(back_s)
    assert scene.ap.mode is Mode.HOLD
    assert [m for t, m in scene.heard if t >= back_s and m.get_type() == "GLOBAL_POSITION_INT"]
    assert scene.ap.set_mode(Mode.LOITER).accepted


def test_a_silent_receiver_is_no_position_after_it_goes_stale(scene) -> None:  # type: ignore[no-untyped-def]
    scene.start_going_north()
    cut_s = scene.world.time_s
    n_cut, e_cut, _ = scene.truth_at(cut_s)
    scene.boards.silent.add("gps")  # no fix at all: the old last fix must not be trusted
    scene.run(12.0)
    hold_s = scene.mode_change_after(cut_s, Mode.HOLD)
    limit_s = 2.0 + scene.ap.params.get("FS_POS_TIMEOUT") + FAILSAFE.period_s + 0.02
    assert hold_s - cut_s <= limit_s  # GPS_STALE_S, then the timeout
    reaction("GPS silent (receiver cut -> HOLD)", hold_s - cut_s)
    off_s = scene.thrusters_off_after(cut_s)
    assert off_s - cut_s <= 2.0 + 0.5 + 0.06  # GPS_STALE_S after the last fix, and a tick
    reaction("GPS silent (receiver cut -> thrusters zero)", off_s - cut_s)
    n, e, v = scene.truth_at(scene.world.time_s)
    print(f"GPS silent: she went {math.hypot(n - n_cut, e - e_cut):.1f} m further (truth)")
    assert math.hypot(n - n_cut, e - e_cut) < 5.0 and v < 0.15
    assert any(t.startswith("GPS failsafe: receiver silent") for t in scene.texts(cut_s))
    raw = [m for t, m in scene.heard if t >= cut_s + 2.5 and m.get_type() == "GPS_RAW_INT"]
    assert raw and all(m.fix_type == M.GPS_FIX_TYPE_NO_GPS for m in raw)
    assert not scene.ap.nav.has_position(scene.world.time_s)
    scene.boards.silent.clear()
    back_s = scene.world.time_s
    scene.run(3.0)
    assert "GPS failsafe cleared" in scene.texts(back_s)


def test_poor_accuracy_counts_as_lost_position_and_gps_raw_int_says_how_poor(scene) -> None:  # type: ignore[no-untyped-def]
    scene.start_going_north()
    cut_s = scene.world.time_s
    spec = scene.sim.gps.spec
    scene.sim.gps.spec = dataclasses.replace(spec, gps_sigma_m=6.0)  # multipath by a quay
    scene.run(scene.ap.params.get("FS_POS_TIMEOUT") + 2.0)
    hold_s = scene.mode_change_after(cut_s, Mode.HOLD)
    assert hold_s - cut_s <= 0.5 + scene.ap.params.get("FS_POS_TIMEOUT") + FAILSAFE.period_s + 0.02
    reaction("GPS degraded (eph above 8 m -> HOLD)", hold_s - cut_s)
    # eph = √2 · 6 m scaled by HDOP/HDOP_ref: 8.5 m with 12 satellites, more with fewer
    said = [t for t in scene.texts(cut_s) if t.startswith("GPS failsafe: accuracy")]
    assert said and said[0].endswith("m > 8 m") and float(said[0].split()[3]) > 8.0
    raw = [m for t, m in scene.heard if t >= cut_s + 0.6 and m.get_type() == "GPS_RAW_INT"]
    assert raw and all(m.h_acc > 8000 for m in raw)  # eph, as the receiver says
    scene.sim.gps.spec = spec
    back_s = scene.world.time_s
    scene.run(2.0)
    assert "GPS failsafe cleared" in scene.texts(back_s) and scene.ap.mode is Mode.HOLD


# --------------------------------------------------------------------- IMU/compass
@pytest.mark.parametrize("sensor", ["compass", "imu"])
def test_a_silent_heading_sensor_stops_her_in_hold(scene, sensor: str) -> None:  # type: ignore[no-untyped-def]
    scene.start_going_north()
    cut_s = scene.world.time_s
    n_cut, e_cut, _ = scene.truth_at(cut_s)
    scene.boards.silent.add(sensor)
    scene.run(10.0)
    hold_s = scene.mode_change_after(cut_s, Mode.HOLD)
    stale_s = 1.0 if sensor == "compass" else 0.2  # navigation's COMPASS/IMU_STALE_S
    assert hold_s - cut_s <= stale_s + scene.ap.params.get("FS_AHRS_TIMEOUT") \
        + FAILSAFE.period_s + 0.02
    reaction(f"{sensor} silent -> HOLD", hold_s - cut_s)
    reaction(f"{sensor} silent -> thrusters zero", scene.thrusters_off_after(cut_s) - cut_s)
    n, e, v = scene.truth_at(scene.world.time_s)
    print(f"{sensor} silent: she went {math.hypot(n - n_cut, e - e_cut):.1f} m further (truth)")
    assert math.hypot(n - n_cut, e - e_cut) < 4.0 and v < 0.15
    name = "IMU" if sensor == "imu" else "compass"
    assert any(t.startswith(f"AHRS failsafe: {name} silent") for t in scene.texts(cut_s))
    assert all(unhealthy(m, M.MAV_SYS_STATUS_AHRS) for m in scene.sys_status(hold_s + 0.5))
    scene.boards.silent.clear()
    back_s = scene.world.time_s
    scene.run(3.0)
    assert "AHRS failsafe cleared" in scene.texts(back_s) and scene.ap.mode is Mode.HOLD
    assert not any(unhealthy(m, M.MAV_SYS_STATUS_AHRS) for m in scene.sys_status(back_s + 2.0))


# ------------------------------------------------------------------------ battery
def test_a_draining_battery_sends_her_home_then_stops_her_when_critical(scene) -> None:  # type: ignore[no-untyped-def]
    scene.start_going_north()
    params = scene.ap.params
    timeout_s = params.get("FS_BATT_TIMEOUT")
    cap = scene.sim.capacity_wh
    low_s = scene.world.time_s
    scene.sim.battery_wh = cap * (params.get("FS_BATT_LOW_PCT") - 1.0) / 100.0
    scene.run(timeout_s + 3.0)
    rtl_s = scene.mode_change_after(low_s, Mode.RTL)
    # the board reports at 1 Hz; then the timeout; then ≤ 0.1 s
    assert timeout_s <= rtl_s - low_s <= timeout_s + 1.0 + FAILSAFE.period_s + 0.02
    reaction("battery low -> RTL", rtl_s - low_s)
    assert any(t.startswith("Battery low failsafe") for t in scene.texts(low_s))
    assert all(unhealthy(m, M.MAV_SYS_STATUS_SENSOR_BATTERY)
               for m in scene.sys_status(low_s + 1.5))
    scene.run(10.0)  # she turns about, then heads home
    n0, e0, _ = scene.truth_at(rtl_s)
    n1, e1, _ = scene.truth_at(scene.world.time_s)
    assert math.hypot(n1, e1) < math.hypot(n0, e0) - 3.0  # by truth, heading home
    crit_s = scene.world.time_s
    scene.sim.battery_wh = cap * (params.get("FS_BATT_CRT_PCT") - 1.0) / 100.0
    scene.run(timeout_s + 8.0)
    hold_s = scene.mode_change_after(crit_s, Mode.HOLD)
    assert timeout_s <= hold_s - crit_s <= timeout_s + 1.0 + FAILSAFE.period_s + 0.02
    reaction("battery critical -> HOLD (over RTL)", hold_s - crit_s)
    assert any(t.startswith("Battery critical failsafe") for t in scene.texts(crit_s))
    assert scene.truth_at(scene.world.time_s)[2] < 0.15  # stopped, by truth
    # A fresh battery: both clear; she stays in HOLD; she may be armed again.
    swap_s = scene.world.time_s
    scene.sim.battery_wh = cap
    scene.run(3.0)
    texts = scene.texts(swap_s)
    assert "Battery low failsafe cleared" in texts and "Battery critical failsafe cleared" in texts
    assert scene.ap.mode is Mode.HOLD and not scene.ap.failsafes.triggered


def test_a_triggered_battery_failsafe_forbids_arming(scene) -> None:  # type: ignore[no-untyped-def]
    scene.run(2.0)
    scene.sim.battery_wh = scene.sim.capacity_wh * 0.05
    scene.run(scene.ap.params.get("FS_BATT_TIMEOUT") + 2.0)
    outcome = scene.ap.arm()
    assert not outcome.accepted and "Battery critical failsafe" in outcome.reason


# -------------------------------------------------------------------------- fence
def upload_fence(ap, items) -> None:  # type: ignore[no-untyped-def]
    ap.missions.replace(MissionType.FENCE, items)
    ap.mission_replaced(MissionType.FENCE)


def test_driven_at_an_inclusion_fence_she_keeps_station_inside_it(scene) -> None:  # type: ignore[no-untyped-def]
    from mission.items import FENCE_POLYGON_VERTEX_INCLUSION

    half_m = 40.0
    upload_fence(scene.ap, square(0, FENCE_POLYGON_VERTEX_INCLUSION, half_m))
    margin_m = scene.ap.params.get("FENCE_MARGIN")
    scene.start_going_north(distance_m=200.0)  # straight at the north edge
    scene.run(40.0)
    loiter_s = scene.mode_change_after(0.0, Mode.LOITER)
    # When she crossed the margin line by truth, and where she got to.
    cross_s = next(t for t, _, n, _, _ in scene.track if n >= half_m - margin_m)
    # The breach is judged on the estimate, whose GPS error may lead or lag the truth.
    reaction("fence: LOITER minus truth crossing the margin line", loiter_s - cross_s)
    [trig] = [e for e in scene.ap.failsafes.history if e.kind == "triggered"]
    reaction("fence: breach judged -> LOITER", loiter_s - trig.time_s)
    furthest_m = max(n for _, _, n, _, _ in scene.track)
    print(f"fence: the margin line at {half_m - margin_m:.0f} m, the fence at {half_m:.0f} m; "
          f"furthest north {furthest_m:.1f} m (truth)")
    assert furthest_m < half_m  # never across the real line
    assert any(t.startswith("Fence failsafe: outside inclusion polygon 1")
               for t in scene.texts())
    sys = scene.sys_status(loiter_s + 0.5, loiter_s + 2.0)
    assert sys and all(unhealthy(m, M.MAV_SYS_STATUS_GEOFENCE) for m in sys)
    # She keeps station where the breach was seen, which the position estimate (at the
    # last fix) puts a little inside the margin line: there the breach clears, and she
    # stays in LOITER, for the operator to decide.
    [cleared] = [e for e in scene.ap.failsafes.history if e.kind == "cleared"]
    assert cleared.mode is Mode.LOITER and "Fence failsafe cleared" in scene.texts(loiter_s)
    assert scene.ap.mode is Mode.LOITER
    assert half_m - margin_m - 3.0 < scene.truth_at(scene.world.time_s)[0] < half_m
    # The operator sends her back inside; nothing more is breached.
    back_s = scene.world.time_s
    assert scene.ap.go_to(*ORIGIN.to_lat_lon(0.0, 0.0)).accepted
    scene.run(20.0)
    assert scene.ap.mode is Mode.GUIDED and scene.truth_at(scene.world.time_s)[0] < 25.0
    assert not any(unhealthy(m, M.MAV_SYS_STATUS_GEOFENCE) for m in scene.sys_status(back_s))


def test_driven_at_an_exclusion_circle_she_stops_short_of_it(scene) -> None:  # type: ignore[no-untyped-def]
    from mission.items import FENCE_CIRCLE_EXCLUSION

    center_n_m, radius_m = 45.0, 10.0
    upload_fence(scene.ap, [fence_item(0, FENCE_CIRCLE_EXCLUSION, radius_m, center_n_m, 0.0)])
    scene.start_going_north(distance_m=200.0)
    scene.run(30.0)
    assert scene.mode_change_after(0.0, Mode.LOITER)
    closest_m = min(math.hypot(n - center_n_m, e) for _, _, n, e, _ in scene.track)
    print(f"exclusion circle of {radius_m:.0f} m: closest approach {closest_m:.1f} m from "
          f"its centre (truth)")
    assert closest_m > radius_m
    assert any(t.startswith("Fence failsafe: inside exclusion circle 1") for t in scene.texts())


def test_a_fence_that_makes_no_zones_is_reported_not_enforced(scene) -> None:  # type: ignore[no-untyped-def]
    from mission.items import FENCE_POLYGON_VERTEX_INCLUSION

    upload_fence(scene.ap, square(0, FENCE_POLYGON_VERTEX_INCLUSION, 40.0)[:3])
    scene.run(2.0)
    assert any(t.startswith("Fence not enforced") for t in scene.texts())
    assert scene.ap.failsafes.reason("Fence") is None


# ------------------------------------------------------------------ the rules
def test_rtl_without_a_position_falls_back_to_hold(scene) -> None:  # type: ignore[no-untyped-def]
    """GCS lost while the GPS is out too: RTL is refused (no position), so HOLD."""
    scene.ap.params.set("FS_POS_ACTION", 0)  # the position failsafe only reports
    scene.heartbeats = True
    scene.start_going_north()
    lose_every_satellite(scene.sim)
    scene.heartbeats = False
    scene.run(scene.ap.params.get("FS_GCS_TIMEOUT") + 3.0)
    assert scene.ap.mode is Mode.HOLD
    texts = scene.texts()
    assert "GCS failsafe: RTL needs a GPS position, HOLD" in texts and "Mode RTL" not in texts
    assert scene.truth_at(scene.world.time_s)[2] < 0.15


def test_no_failsafe_takes_her_out_of_hold(scene) -> None:  # type: ignore[no-untyped-def]
    scene.heartbeats = True
    scene.start_going_north()
    assert scene.ap.set_mode(Mode.HOLD).accepted  # the operator stops her
    scene.heartbeats = False
    scene.run(scene.ap.params.get("FS_GCS_TIMEOUT") + 3.0)
    assert scene.ap.failsafes.triggered == ["GCS"] and scene.ap.mode is Mode.HOLD
    assert any(t.startswith("GCS failsafe") for t in scene.texts())  # still said


class PartnerSilent:
    """A later cause through the generic hook, shaped like the docking partner's link:
    silent for more than 2 s is lost. The test says when the partner was heard."""

    name = "Partner"
    sensor_bit = M.MAV_SYS_STATUS_SENSOR_PROXIMITY

    def __init__(self) -> None:
        self.last_heard_s: float | None = None

    def monitored(self) -> bool:
        return self.last_heard_s is not None

    def check(self, now_s: float) -> str | None:
        assert self.last_heard_s is not None
        return f"silent {now_s - self.last_heard_s:.0f} s" if now_s - self.last_heard_s > 2 \
            else None

    def action(self):  # type: ignore[no-untyped-def]
        from companion.failsafe import Action
        return Action.LOITER

    def timeout_s(self) -> float:
        return 1.0


def test_a_later_cause_registers_and_is_run_like_the_others(scene) -> None:  # type: ignore[no-untyped-def]
    partner = PartnerSilent()
    scene.ap.failsafes.register(partner)
    with pytest.raises(ValueError, match="registered already"):
        scene.ap.failsafes.register(PartnerSilent())
    scene.start_going_north()
    partner.last_heard_s = scene.world.time_s
    scene.run(6.0)
    loiter_s = scene.mode_change_after(0.0, Mode.LOITER)
    assert loiter_s - partner.last_heard_s == pytest.approx(3.0, abs=0.15)  # 2 s, then 1 s
    assert any(t.startswith("Partner failsafe: silent") for t in scene.texts())
    assert all(unhealthy(m, M.MAV_SYS_STATUS_SENSOR_PROXIMITY)
               for m in scene.sys_status(loiter_s + 0.5))
    partner.last_heard_s = scene.world.time_s  # heard again
    scene.run(1.5)  # cleared after CLEAR_AFTER_S, before 2 s of silence again
    assert "Partner failsafe cleared" in scene.texts(loiter_s) and scene.ap.mode is Mode.LOITER


def test_a_fence_breach_does_not_clear_because_the_gps_went_out(scene) -> None:  # type: ignore[no-untyped-def]
    from mission.items import FENCE_POLYGON_VERTEX_INCLUSION

    scene.ap.params.set("FENCE_MARGIN", 20.0)
    upload_fence(scene.ap, square(0, FENCE_POLYGON_VERTEX_INCLUSION, 30.0))
    scene.run(5.0)
    assert scene.ap.arm().accepted and scene.ap.go_to(*ORIGIN.to_lat_lon(200.0, 0.0)).accepted
    scene.run(20.0)  # breached at the 10 m margin line: she keeps station about there
    assert scene.ap.mode is Mode.LOITER
    scene.ap.params.set("FENCE_MARGIN", 25.0)  # now she stands some 15 m into the band
    scene.run(1.0)
    assert "Fence" in scene.ap.failsafes.triggered
    out_s = scene.world.time_s
    lose_every_satellite(scene.sim)
    scene.run(8.0)
    assert "Fence" in scene.ap.failsafes.triggered
    assert "Fence failsafe cleared" not in scene.texts(out_s)


@pytest.mark.parametrize("eph_m", [math.nan, math.inf, 9.0])
def test_a_fix_whose_accuracy_is_unknown_or_poor_is_no_position(eph_m: float) -> None:
    """A receiver reporting eph NaN cannot be trusted more than one reporting 9 m: both
    trip FS_POS_EPH_MAX (8 m); NaN once slipped through `eph > max`."""
    from companion.boards import GpsFix
    from companion.failsafe import PositionLost
    from companion.navigation import Navigation
    from params import ParamStore
    from params.catalog import all_params

    nav = Navigation()
    good = GpsFix(0.0, 30.0, -96.0, 0.0, 3, 12, 0.9, 0.0, 0.0, 2.0)
    nav.update(SensorFrame(gps=[good]))
    lost = PositionLost(nav, ParamStore(all_params(), None))
    assert lost.check(0.5) is None
    nav.update(SensorFrame(gps=[dataclasses.replace(good, time_s=1.0, eph_m=eph_m)]))
    assert lost.check(1.5) is not None and "accuracy" in lost.check(1.5)
