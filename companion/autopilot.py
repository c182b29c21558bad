"""The vehicle's brain: modes, arming, home, the mission executor and the control cascade.

`Autopilot.step` is called at the sensor rate with the current time. It reads the
boards, runs outer loop B (GPS guidance) and the inner heading/speed loop at the
rates in `loop_rates`, and commands the thrusters. Commands from any GCS arrive as
method calls that return an `Outcome` (accepted, or refused with a reason), and
what happened is published as `events` for the MAVLink bridge to send.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

from companion import mixer
from companion.boards import Boards
from companion.clock import Clock
from companion.geo import LocalFrame, distance_bearing
from companion.guidance import waypoint_setpoint
from companion.heading_speed import HeadingSpeedController, HeadingSpeedGains
from companion.loop_rates import GUIDANCE, INNER_LOOP, Schedule
from companion.mission_executor import (
    CurrentChanged,
    HomeRequested,
    ItemReached,
    MissionExecutor,
    MissionFinished,
    NavTarget,
    SpeedChanged,
)
from companion.modes import Mode
from companion.navigation import NavState
from mission.items import MissionItem, MissionType
from mission.store import MissionStore
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("ARMING_CHECK", ParamType.INT32, 1, 0, 1, "",
             "Run the pre-arm checks (GPS fix, fresh sensors, home) before arming.",
             values=((0, "Disabled"), (1, "Enabled"))),
    ParamDef("ARMING_GPS_SATS", ParamType.INT32, 6, 0, 30, "",
             "Fewest satellites the GPS must see for the boat to arm."),
    ParamDef("MANUAL_TIMEOUT", ParamType.REAL32, 1.0, 0.1, 10.0, "s",
             "MANUAL mode stops the thrusters when no manual control arrives for this long."),
    ParamDef("MOT_TEST_MAX", ParamType.REAL32, 10.0, 0.5, 60.0, "s",
             "Longest a motor test may run."),
)

FORCE_MAGIC = 21196  # MAVLink's "force" value for arm/disarm param2
BRAKE_ABOVE_M_S = 0.08  # keeping station: reverse thrust to stop while faster than this
LOITER_SPEED_M_S = 0.5  # keeping station: the most she may hurry back to the point
AIM_AT_FRACTION = 0.6  # keeping station: beyond this share of LOIT_RADIUS, face the point


class Severity(Enum):
    """MAV_SEVERITY values used in STATUSTEXT."""

    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


@dataclass(frozen=True)
class StatusText:
    severity: Severity
    text: str


@dataclass(frozen=True)
class Outcome:
    accepted: bool
    reason: str = ""
    failed: bool = False
    """True when the request was valid but could not be carried out (MAV_RESULT_FAILED)."""


ACCEPTED = Outcome(True)


def denied(reason: str) -> Outcome:
    return Outcome(False, reason)


def failed(reason: str) -> Outcome:
    return Outcome(False, reason, failed=True)


@dataclass(frozen=True)
class HomeChanged:
    lat_deg: float
    lon_deg: float


AutopilotEvent = StatusText | ItemReached | CurrentChanged | HomeChanged


@dataclass
class MotorTest:
    motor: int
    demand: float
    until_s: float


class Autopilot:
    def __init__(
        self, params: ParamStore, boards: Boards, clock: Clock, missions: MissionStore,
        home_is_item_zero: bool = False,
    ) -> None:
        self.params = params
        self.boards = boards
        self.clock = clock
        self.missions = missions
        self.home_is_item_zero = home_is_item_zero
        self.nav = NavState()
        self.mode = Mode.HOLD
        self.armed = False
        self.home: tuple[float, float] | None = None
        self.events: deque[AutopilotEvent] = deque()
        self.thrust: tuple[float, float] = (0.0, 0.0)
        self.cruise_speed_m_s: float = params.get("WP_SPEED")
        self.executor = self._new_executor()
        self._schedule = Schedule()
        self._inner = HeadingSpeedController()
        self._target: NavTarget | None = None
        self._setpoint_heading_rad = 0.0
        self._setpoint_speed_m_s = 0.0
        self._loiter_returning = False
        self._braking = False
        self._aiming = False
        self._manual: tuple[float, float, float] | None = None  # surge, yaw, time_s
        self._motor_test: MotorTest | None = None
        params.on_change(self._on_param_change)

    # ----------------------------------------------------------------- loop
    def step(self) -> None:
        now = self.clock.now_s()
        self.nav.update(self.boards.read())
        if self.home is None and self.nav.has_position():
            self.home = self.nav.position()
            self.events.append(HomeChanged(*self.home))
            self.say(Severity.INFO, "Home set to first GPS fix")
        if self._schedule.due(GUIDANCE.name, now):
            self._guidance(now)
        if self._schedule.due(INNER_LOOP.name, now):
            self._inner_loop(now)

    def _guidance(self, now: float) -> None:
        if not self.armed or not self.mode.is_autonomous or not self.nav.has_position():
            return
        lat, lon = self.nav.position()
        if self.mode is Mode.AUTO and not self.executor.finished:
            target, mission_events = self.executor.step(
                now, lat, lon, self.home or (lat, lon), self.params.get("WP_RADIUS"))
            for ev in mission_events:
                self._on_mission_event(ev)
            if target is not None:
                self._target = target
        elif self._target is not None and not self._target.loiter:
            dist, _ = distance_bearing(lat, lon, self._target.lat_deg, self._target.lon_deg)
            if dist <= self._target.radius_m:
                t = self._target
                self._target = NavTarget(t.lat_deg, t.lon_deg, self.params.get("LOIT_RADIUS"),
                                         loiter=True)
                self.say(Severity.INFO, f"{self.mode.name}: arrived, keeping station")
        if self._target is None:
            return
        dist, bearing = distance_bearing(lat, lon, self._target.lat_deg, self._target.lon_deg)
        if self._target.loiter:
            radius = self.params.get("LOIT_RADIUS")
            if dist > radius:
                self._loiter_returning = True
            elif dist < 0.3 * radius:
                self._loiter_returning = False
            if not self._loiter_returning:
                self._setpoint_speed_m_s = 0.0
                self._braking = self.nav.speed_m_s() > BRAKE_ABOVE_M_S
                # Drifting off: turn to face the point now, so she can drive straight back.
                self._aiming = dist > AIM_AT_FRACTION * radius
                self._setpoint_heading_rad = bearing
                return
            self._aiming = False
            # Back towards the point, slowing as it nears so she does not coast through.
            sp = waypoint_setpoint(dist, bearing, min(LOITER_SPEED_M_S, self.cruise_speed_m_s),
                                   3.0 * radius, min_speed_m_s=0.1)
        else:
            sp = waypoint_setpoint(dist, bearing, self.cruise_speed_m_s,
                                   self.params.get("WP_SLOW_DIST"))
        self._setpoint_heading_rad = sp.heading_rad
        self._setpoint_speed_m_s = sp.speed_m_s

    def _inner_loop(self, now: float) -> None:
        left = right = 0.0
        limit = self.params.get("MOT_THR_MAX") / 100.0
        if self._motor_test is not None:
            if now >= self._motor_test.until_s:
                self._motor_test = None
                self.say(Severity.INFO, "Motor test finished")
            else:
                mt = self._motor_test
                left = mt.demand if mt.motor in (0, 1) else 0.0
                right = mt.demand if mt.motor in (0, 2) else 0.0
        elif self.armed and self.mode is Mode.MANUAL:
            if self._manual and now - self._manual[2] <= self.params.get("MANUAL_TIMEOUT"):
                left, right = mixer.mix_differential(self._manual[0], self._manual[1], limit)
        elif (self.armed and self.mode.is_autonomous and self._aiming and not self._braking
              and self.nav.fresh(now)["compass"]):
            demand = self._inner.update(self._setpoint_heading_rad, 0.0, self.nav.yaw_rad,
                                        self.nav.yaw_rate_rad_s, self.nav.speed_m_s(),
                                        self._gains(), INNER_LOOP.period_s)
            left, right = mixer.mix_differential(0.0, demand.yaw, limit)
        elif (self.armed and self.mode.is_autonomous and self._braking
              and self._setpoint_speed_m_s == 0):
            # Arrived with way on: back the thrusters until she has (nearly) stopped.
            if self.nav.speed_m_s() > BRAKE_ABOVE_M_S:
                brake = -min(1.0, self.params.get("ATC_SPD_FF") * 2 * self.nav.speed_m_s())
                left, right = mixer.mix_differential(brake, 0.0, limit)
            else:
                self._braking = False
        elif (self.armed and self.mode.is_autonomous and self._target is not None
              and self._setpoint_speed_m_s > 0 and self.nav.fresh(now)["compass"]):
            demand = self._inner.update(
                self._setpoint_heading_rad, self._setpoint_speed_m_s, self.nav.yaw_rad,
                self.nav.yaw_rate_rad_s, self.nav.speed_m_s(), self._gains(),
                INNER_LOOP.period_s)
            left, right = mixer.mix_differential(demand.surge, demand.yaw, limit)
        if left == right == 0.0:
            self._inner.reset()  # stopped (drifting, braking, disarmed): start afresh
        self.thrust = (left, right)
        self.boards.command_thrusters(left, right)

    def _gains(self) -> HeadingSpeedGains:
        p = self.params
        return HeadingSpeedGains(p.get("ATC_HDG_P"), p.get("ATC_HDG_D"), p.get("ATC_SPD_FF"),
                                 p.get("ATC_SPD_P"), math.radians(p.get("ATC_TURN_ANG")),
                                 p.get("ATC_SPD_I"))

    # ------------------------------------------------------------- commands
    def arming_failures(self) -> list[str]:
        """Why the boat may not arm right now (empty when it may)."""
        now = self.clock.now_s()
        fresh = self.nav.fresh(now)
        reasons = []
        if self.nav.gps is None or self.nav.gps.fix_type < 3:
            reasons.append("GPS: no 3D fix")
        elif self.nav.gps.satellites < self.params.get("ARMING_GPS_SATS"):
            reasons.append(f"GPS: {self.nav.gps.satellites} satellites")
        for sensor in ("gps", "compass", "imu"):
            if not fresh[sensor]:
                reasons.append(f"{sensor.upper()} data stale")
        if self.home is None:
            reasons.append("home not set")
        return reasons

    def arm(self, force: bool = False) -> Outcome:
        if self.armed:
            return ACCEPTED
        if self.params.get("ARMING_CHECK") and not force:
            reasons = self.arming_failures()
            if reasons:
                return failed("Arm: " + ", ".join(reasons))
        self.armed = True
        self._motor_test = None
        self.say(Severity.INFO, "Armed" + (" (forced)" if force else ""))
        if self.mode.is_autonomous:
            self._enter(self.mode)
        return ACCEPTED

    def disarm(self, force: bool = False) -> Outcome:
        """Always allowed: a boat is never "in the air", and stopping is the safe state.

        `force` is accepted for the protocol's sake and changes nothing.
        """
        if self.armed:
            self.armed = False
            self.say(Severity.INFO, "Disarmed")
        return ACCEPTED

    def set_mode(self, mode: Mode) -> Outcome:
        if mode.is_autonomous and not self.nav.has_position():
            return failed(f"{mode.name} needs a GPS position")
        if mode is Mode.AUTO and not self.executor.has_items:
            return failed("AUTO needs a mission")
        if mode is Mode.RTL and self.home is None:
            return failed("RTL needs a home position")
        changed = mode is not self.mode
        self.mode = mode
        self._enter(mode)
        if changed:
            self.say(Severity.INFO, f"Mode {mode.name}")
        return ACCEPTED

    def _enter(self, mode: Mode) -> None:
        self._target = None
        self._setpoint_speed_m_s = 0.0
        self._loiter_returning = False
        self._aiming = False
        self._schedule = Schedule(start_s=self.clock.now_s())  # run guidance now
        if not self.nav.has_position():
            return
        lat, lon = self.nav.position()
        if mode is Mode.LOITER or mode is Mode.GUIDED:
            self._target = NavTarget(lat, lon, self.params.get("LOIT_RADIUS"), loiter=True)
        elif mode is Mode.RTL and self.home is not None:
            self._target = NavTarget(*self.home, self.params.get("WP_RADIUS"), loiter=False)
        elif mode is Mode.AUTO and self.executor.finished:
            self._target = NavTarget(lat, lon, self.params.get("LOIT_RADIUS"), loiter=True)

    def start_mission(self, first: int | None = None) -> Outcome:
        if not self.executor.has_items:
            return failed("no mission")
        if first is not None:
            if not self.executor.first_seq <= first < len(self.executor.items):
                return denied(f"no mission item {first}")
            self.executor.set_current(first)
            self.events.append(CurrentChanged(first))
        elif self.executor.finished:
            self.executor.set_current(self.executor.first_seq)
            self.events.append(CurrentChanged(self.executor.current))
        return self.set_mode(Mode.AUTO)

    def set_current_item(self, seq: int) -> Outcome:
        if not 0 <= seq < len(self.executor.items):
            return denied(f"no mission item {seq}")
        self.executor.set_current(max(seq, self.executor.first_seq))
        self.events.append(CurrentChanged(self.executor.current))
        if self.mode is Mode.AUTO:
            self._enter(Mode.AUTO)
        return ACCEPTED

    def go_to(self, lat_deg: float, lon_deg: float) -> Outcome:
        """GUIDED "go to": drive to the point, then keep station there."""
        if not self.nav.has_position():
            return failed("go to needs a GPS position")
        if self.mode is not Mode.GUIDED:
            outcome = self.set_mode(Mode.GUIDED)
            if not outcome.accepted:
                return outcome
        self._target = NavTarget(lat_deg, lon_deg, self.params.get("WP_RADIUS"), loiter=False)
        self._schedule = Schedule(start_s=self.clock.now_s())
        return ACCEPTED

    def set_speed(self, speed_m_s: float) -> Outcome:
        if not 0 < speed_m_s <= 3.0:
            return denied(f"speed {speed_m_s:g} m/s outside 0..3")
        self.cruise_speed_m_s = speed_m_s
        return ACCEPTED

    def set_home(self, lat_deg: float | None = None, lon_deg: float | None = None) -> Outcome:
        if lat_deg is None or lon_deg is None:
            if not self.nav.has_position():
                return failed("no GPS position for home")
            lat_deg, lon_deg = self.nav.position()
        self.home = (lat_deg, lon_deg)
        self.events.append(HomeChanged(lat_deg, lon_deg))
        self.say(Severity.INFO, "Home position set")
        return ACCEPTED

    def motor_test(self, motor: int, demand: float, duration_s: float) -> Outcome:
        if self.armed:
            return denied("motor test only while disarmed")
        if motor not in (0, 1, 2) or not -1 <= demand <= 1 or duration_s <= 0:
            return denied("motor test: bad motor, throttle or duration")
        duration_s = min(duration_s, self.params.get("MOT_TEST_MAX"))
        self._motor_test = MotorTest(motor, demand, self.clock.now_s() + duration_s)
        self.say(Severity.INFO, f"Motor test: motor {motor} at {demand * 100:.0f}%")
        return ACCEPTED

    def manual_control(self, surge: float, yaw: float) -> None:
        self._manual = (max(-1.0, min(1.0, surge)), max(-1.0, min(1.0, yaw)), self.clock.now_s())

    def mission_replaced(self, mission_type: MissionType) -> None:
        """The stored list changed: restart the executor on the new mission."""
        if mission_type is not MissionType.MISSION:
            return
        self.executor = self._new_executor()
        self.events.append(CurrentChanged(self.executor.current))
        if self.mode is Mode.AUTO:
            self.set_mode(Mode.LOITER if self.nav.has_position() else Mode.HOLD)
            self.say(Severity.WARNING, "Mission changed while in AUTO: keeping station")

    # ------------------------------------------------------------- helpers
    def say(self, severity: Severity, text: str) -> None:
        self.events.append(StatusText(severity, text))

    def _new_executor(self) -> MissionExecutor:
        items: list[MissionItem] = self.missions.get(MissionType.MISSION)
        return MissionExecutor(items, first_seq=1 if self.home_is_item_zero else 0)

    def _on_mission_event(self, ev: object) -> None:
        if isinstance(ev, ItemReached | CurrentChanged):
            self.events.append(ev)
        elif isinstance(ev, SpeedChanged):
            self.cruise_speed_m_s = ev.speed_m_s
        elif isinstance(ev, HomeRequested):
            self.set_home(ev.lat_deg, ev.lon_deg)
        elif isinstance(ev, MissionFinished):
            self.say(Severity.INFO, "Mission complete: keeping station")

    def _on_param_change(self, name: str, value: float) -> None:
        if name == "WP_SPEED":
            self.cruise_speed_m_s = value

    def local_frame(self) -> LocalFrame | None:
        return LocalFrame(*self.home) if self.home else None

