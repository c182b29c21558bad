"""Failsafes: what the boat does, and says, when something she relies on goes away.

One failsafe per cause, each with an action parameter and a timeout parameter. A cause
is anything with a `check(now_s)` that names what is wrong (or None); `Failsafes`
runs the same state machine over every one, as ArduPilot Rover's `failsafe_trigger`
does for its own:

1. *detected*: the check names a reason; the cause's SYS_STATUS bit reads unhealthy;
2. *triggered*: the reason has lasted the cause's timeout; a CRITICAL STATUSTEXT says
   which failsafe and why, and, if she is armed, the action's mode is entered;
3. *cleared*: the check has named nothing for `CLEAR_AFTER_S`; an INFO STATUSTEXT says so
   and the bit reads healthy again. The mode stays: as in ArduPilot, only the operator
   takes her back to AUTO (or anything else).

Rules for the action (decided here; ArduPilot's where it has one):

* actions apply only while armed (a disarmed boat's thrusters are off already); a
  failsafe that triggered while disarmed acts when she is armed with it still active;
* HOLD is never left by a failsafe, and RTL only for HOLD (ArduPilot: no failsafe
  changes RTL or HOLD); a failsafe whose mode is the current one does nothing;
* RTL and LOITER need a position (and RTL a home). Refused, the action falls back to
  HOLD, as Rover's RTL falls through to Hold. HOLD is thrusters at zero, which is also
  what every mode flies while there is no position (`Navigation.state` is None then):
  without a position no loop can steer, so stopping is the only honest action, and she
  drifts with the current until a fix returns or someone fetches her.

The causes here: the GCS's heartbeat (only once one has been heard, as ArduPilot
waits for the first; counted on the link clock, as every link timing is), the position
(no fix, a silent receiver, or accuracy worse than `FS_POS_EPH_MAX`), the IMU or compass
gone silent, the battery low and critical, and the geofence (`fence`). Later causes
(the docking target lost, a partner's link, the boom's tension) `register` their own.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, Protocol

from pymavlink.dialects.v20 import common as mavlink

from companion.clock import Clock
from companion.fence import Fence, FenceError
from companion.modes import Mode
from companion.navigation import COMPASS_STALE_S, GPS_STALE_S, IMU_STALE_S, Navigation
from mission.items import MissionItem, MissionType
from mission.store import MissionStore
from params import ParamDef, ParamStore, ParamType

if TYPE_CHECKING:
    from companion.autopilot import Autopilot


class Action(IntEnum):
    """What a failsafe does; 0-2 numbered as Rover's FS_ACTION numbers them."""

    NONE = 0
    """Report only."""
    RTL = 1
    HOLD = 2
    LOITER = 3
    """Keep station where she is (Rover has no such failsafe action; a boat needs one)."""


ACTION_VALUES = ((0, "Report only"), (1, "RTL"), (2, "HOLD"), (3, "LOITER"))
ACTION_MODE = {Action.RTL: Mode.RTL, Action.HOLD: Mode.HOLD, Action.LOITER: Mode.LOITER}


def _action(name: str, default: Action, what: str) -> ParamDef:
    return ParamDef(name, ParamType.INT32, int(default), 0, 3, "", what, values=ACTION_VALUES)


def _timeout(name: str, default_s: float, what: str) -> ParamDef:
    return ParamDef(name, ParamType.REAL32, default_s, 0.0, 120.0, "s", what)


PARAMS = (
    _action("FS_GCS_ACTION", Action.RTL,
            "GCS failsafe: what to do when the GCS's heartbeat stops. RTL brings her back "
            "towards the radio."),
    ParamDef("FS_GCS_TIMEOUT", ParamType.REAL32, 5.0, 1.0, 120.0, "s",
             "GCS failsafe: how long without a GCS heartbeat (link time) before it acts."),
    _action("FS_POS_ACTION", Action.HOLD,
            "Position failsafe: what to do with no fix, a silent receiver or poor accuracy."),
    _timeout("FS_POS_TIMEOUT", 5.0,
             "Position failsafe: how long the position must be lost. The thrusters stop at "
             "once without a position; a shorter outage (a bridge) then resumes the mission."),
    ParamDef("FS_POS_EPH_MAX", ParamType.REAL32, 8.0, 0.5, 100.0, "m",
             "Position failsafe: the worst horizontal accuracy (eph, 1 sigma) to steer by."),
    _action("FS_AHRS_ACTION", Action.HOLD,
            "IMU/compass failsafe: what to do when either goes silent."),
    _timeout("FS_AHRS_TIMEOUT", 0.5,
             "IMU/compass failsafe: how long a sensor must be stale before it acts."),
    _action("FS_BATT_LOW_ACT", Action.RTL,
            "Battery failsafe: what to do at FS_BATT_LOW_PCT (home while she can)."),
    _action("FS_BATT_CRT_ACT", Action.HOLD,
            "Battery failsafe: what to do at FS_BATT_CRT_PCT (stop, keep the radio alive)."),
    ParamDef("FS_BATT_LOW_PCT", ParamType.REAL32, 20.0, 0.0, 100.0, "%",
             "Battery failsafe: charge left that counts as low (0: off)."),
    ParamDef("FS_BATT_CRT_PCT", ParamType.REAL32, 10.0, 0.0, 100.0, "%",
             "Battery failsafe: charge left that counts as critical (0: off)."),
    _timeout("FS_BATT_TIMEOUT", 10.0,
             "Battery failsafe: how long the charge must stay low (rides through a sag)."),
    ParamDef("FENCE_ENABLE", ParamType.INT32, 1, 0, 1, "",
             "Enforce the uploaded geofence.", values=((0, "Disabled"), (1, "Enabled"))),
    _action("FENCE_ACTION", Action.LOITER,
            "Fence failsafe: what to do on a breach. LOITER keeps station inside the margin "
            "and never routes her across an exclusion zone, as RTL might."),
    ParamDef("FENCE_MARGIN", ParamType.REAL32, 5.0, 0.0, 100.0, "m",
             "Fence failsafe: breach this far before the fence line, room to stop."),
    _timeout("FENCE_TIMEOUT", 0.0, "Fence failsafe: how long a breach must last."),
)

CLEAR_AFTER_S = 1.0
"""A cause must be absent this long before its failsafe clears: a fix that flickers
back for one epoch, or a boat on the margin line, must not toggle it."""
BATT_CLEAR_PCT = 5.0
"""The charge must rise this far above a threshold to clear it (a sag recovers a little)."""
HISTORY_LEN = 256


class Cause(Protocol):
    """One reason to fail safe: the seam later causes implement and `register`."""

    name: str
    """Short, shown in STATUSTEXT ("GCS", "GPS", "Fence")."""
    sensor_bit: int
    """The MAV_SYS_STATUS_* bit SYS_STATUS reports unhealthy while the cause is present."""

    def monitored(self) -> bool:
        """Whether the cause is watched at all yet (a GCS heard, a fence uploaded)."""
        ...

    def check(self, now_s: float) -> str | None:
        """What is wrong at `now_s` (control time), or None."""
        ...

    def action(self) -> Action: ...

    def timeout_s(self) -> float: ...


@dataclass(frozen=True)
class FailsafeEvent:
    """One step of a failsafe's life, for the log and for tests measuring reactions."""

    time_s: float
    name: str
    kind: str
    """"detected", "triggered" or "cleared"."""
    reason: str
    mode: Mode
    """The mode after the step."""


class _State:
    def __init__(self, cause: Cause) -> None:
        self.cause = cause
        self.since_s: float | None = None
        self.absent_since_s: float | None = None
        self.triggered = False
        self.acted = False
        self.reason = ""


class Failsafes:
    """Every cause's state machine, run by the autopilot at the FAILSAFE loop rate."""

    def __init__(self, autopilot: Autopilot) -> None:
        from companion.autopilot import Severity  # the autopilot owns it, and imports us

        self.ap = autopilot
        self.severity = Severity
        self._states: list[_State] = []
        self.history: deque[FailsafeEvent] = deque(maxlen=HISTORY_LEN)
        params, nav = autopilot.params, autopilot.nav
        for cause in (PositionLost(nav, params), AhrsStale(nav, params),
                      BatteryLow(nav, params, critical=False),
                      BatteryLow(nav, params, critical=True),
                      FenceBreach(nav, params, autopilot.missions, self._say_warning)):
            self.register(cause)

    def register(self, cause: Cause) -> None:
        if any(s.cause.name == cause.name for s in self._states):
            raise ValueError(f"a failsafe named {cause.name!r} is registered already")
        self._states.append(_State(cause))

    # ------------------------------------------------------------------ loop
    def update(self) -> None:
        now = self.ap.clock.now_s()
        for st in self._states:
            cause = st.cause
            reason = cause.check(now) if cause.monitored() else None
            if reason is not None:
                st.absent_since_s = None
                st.reason = reason
                if st.since_s is None:
                    st.since_s = now
                    self._log(now, st, "detected")
                if not st.triggered and now - st.since_s >= cause.timeout_s() - 1e-9:
                    st.triggered = True
                    self.ap.say(self.severity.CRITICAL, f"{cause.name} failsafe: {reason}")
                    self._log(now, st, "triggered")
                if st.triggered and not st.acted and self.ap.armed:
                    st.acted = True
                    self._act(st)
            elif st.since_s is not None:
                if st.absent_since_s is None:
                    st.absent_since_s = now
                if now - st.absent_since_s >= CLEAR_AFTER_S - 1e-9:
                    if st.triggered:
                        self.ap.say(self.severity.INFO, f"{cause.name} failsafe cleared")
                    st.since_s = st.absent_since_s = None
                    st.triggered = st.acted = False
                    self._log(now, st, "cleared")

    def _act(self, st: _State) -> None:
        action = st.cause.action()
        ap = self.ap
        if action is Action.NONE or ap.mode is Mode.HOLD:
            return
        target = ACTION_MODE[action]
        if ap.mode is target or (ap.mode is Mode.RTL and target is not Mode.HOLD):
            return
        outcome = ap.set_mode(target)
        if not outcome.accepted:
            ap.say(self.severity.WARNING, f"{st.cause.name} failsafe: {outcome.reason}, HOLD")
            ap.set_mode(Mode.HOLD)

    # ------------------------------------------------------------- reporting
    @property
    def triggered(self) -> list[str]:
        """The names of the failsafes triggered now."""
        return [s.cause.name for s in self._states if s.triggered]

    def reason(self, name: str) -> str | None:
        """Why the failsafe `name` is detected or triggered, or None while it is clear."""
        for s in self._states:
            if s.cause.name == name:
                return s.reason if s.since_s is not None else None
        raise KeyError(name)

    def sys_status_bits(self) -> tuple[int, int]:
        """(present, unhealthy): the bits of the causes watched, and of those present now."""
        present = unhealthy = 0
        for s in self._states:
            if s.cause.monitored():
                present |= s.cause.sensor_bit
            if s.since_s is not None and s.absent_since_s is None:
                unhealthy |= s.cause.sensor_bit
        return present, unhealthy

    def arming_failures(self) -> list[str]:
        """Failsafes that forbid arming (every one triggered but the GCS's)."""
        return [f"{s.cause.name} failsafe" for s in self._states
                if s.triggered and not isinstance(s.cause, GcsHeartbeatLost)]

    def _say_warning(self, text: str) -> None:
        self.ap.say(self.severity.WARNING, text)

    def _log(self, now_s: float, st: _State, kind: str) -> None:
        self.history.append(FailsafeEvent(now_s, st.cause.name, kind, st.reason, self.ap.mode))


# ---------------------------------------------------------------------- causes
class GcsHeartbeatLost:
    """No HEARTBEAT from any ground station (MAV_TYPE_GCS) for FS_GCS_TIMEOUT of link time.

    The vehicle calls `heard()` for each GCS heartbeat. Until the first, nothing is
    watched: a boat started without a GCS is not in failsafe (ArduPilot waits likewise).
    The bit is RC_RECEIVER: the GCS's joystick is the only pilot input this boat has.
    """

    name = "GCS"
    sensor_bit = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER

    def __init__(self, params: ParamStore, link_clock: Clock) -> None:
        self.params = params
        self.link_clock = link_clock
        self.last_heard_s: float | None = None

    def heard(self) -> None:
        self.last_heard_s = self.link_clock.now_s()

    def monitored(self) -> bool:
        return self.last_heard_s is not None

    def check(self, now_s: float) -> str | None:
        if self.last_heard_s is None:
            return None
        silent_s = self.link_clock.now_s() - self.last_heard_s
        if silent_s > self.params.get("FS_GCS_TIMEOUT"):
            return f"no heartbeat for {silent_s:.0f} s"
        return None

    def action(self) -> Action:
        return Action(self.params.get("FS_GCS_ACTION"))

    def timeout_s(self) -> float:
        return 0.0  # FS_GCS_TIMEOUT is counted in `check`, on the link clock


class PositionLost:
    """No position to steer by: no fix, a receiver silent for GPS_STALE_S, or eph above
    FS_POS_EPH_MAX. Watched from the first fix on."""

    name = "GPS"
    sensor_bit = mavlink.MAV_SYS_STATUS_SENSOR_GPS

    def __init__(self, nav: Navigation, params: ParamStore) -> None:
        self.nav, self.params = nav, params

    def monitored(self) -> bool:
        return self.nav.filter.ready

    def check(self, now_s: float) -> str | None:
        gps = self.nav.gps
        if gps is None:
            return "no receiver"
        silent_s = now_s - gps.time_s
        if silent_s > GPS_STALE_S:
            return f"receiver silent {silent_s:.0f} s"
        if gps.fix_type < mavlink.GPS_FIX_TYPE_2D_FIX:
            return f"no fix, {gps.satellites} satellites"
        eph_max = self.params.get("FS_POS_EPH_MAX")
        if not gps.eph_m <= eph_max:  # NaN: a receiver that cannot say is not trusted
            return f"accuracy {gps.eph_m:.1f} m > {eph_max:g} m"
        return None

    def action(self) -> Action:
        return Action(self.params.get("FS_POS_ACTION"))

    def timeout_s(self) -> float:
        return self.params.get("FS_POS_TIMEOUT")


class AhrsStale:
    """The IMU or the compass silent longer than navigation trusts it (IMU_STALE_S,
    COMPASS_STALE_S): no heading or rates to steer by. Watched once both have spoken."""

    name = "AHRS"
    sensor_bit = mavlink.MAV_SYS_STATUS_AHRS

    def __init__(self, nav: Navigation, params: ParamStore) -> None:
        self.nav, self.params = nav, params

    def monitored(self) -> bool:
        return self.nav.imu is not None and self.nav.compass is not None

    def check(self, now_s: float) -> str | None:
        ages = self.nav.ages(now_s)
        if ages.imu_s > IMU_STALE_S:
            return f"IMU silent {ages.imu_s:.1f} s"
        if ages.compass_s > COMPASS_STALE_S:
            return f"compass silent {ages.compass_s:.1f} s"
        return None

    def action(self) -> Action:
        return Action(self.params.get("FS_AHRS_ACTION"))

    def timeout_s(self) -> float:
        return self.params.get("FS_AHRS_TIMEOUT")


class BatteryLow:
    """The battery board's charge below FS_BATT_LOW_PCT (or FS_BATT_CRT_PCT). It clears
    only once the charge is BATT_CLEAR_PCT above the threshold (a fresh battery), where
    ArduPilot latches until reboot: a boat is recharged afloat."""

    sensor_bit = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY

    def __init__(self, nav: Navigation, params: ParamStore, critical: bool) -> None:
        self.nav, self.params = nav, params
        self.name = "Battery critical" if critical else "Battery low"
        self._pct_param = "FS_BATT_CRT_PCT" if critical else "FS_BATT_LOW_PCT"
        self._act_param = "FS_BATT_CRT_ACT" if critical else "FS_BATT_LOW_ACT"
        self._low = False

    def monitored(self) -> bool:
        return self.nav.battery is not None

    def check(self, now_s: float) -> str | None:
        battery = self.nav.battery
        threshold = self.params.get(self._pct_param)
        if battery is None:
            return None
        pct = battery.remaining_pct
        if pct < threshold:
            self._low = True
        elif pct >= threshold + BATT_CLEAR_PCT or threshold <= 0:
            self._low = False
        return f"{pct:.0f}% left, {battery.voltage_v:.1f} V" if self._low else None

    def action(self) -> Action:
        return Action(self.params.get(self._act_param))

    def timeout_s(self) -> float:
        return self.params.get("FS_BATT_TIMEOUT")


class FenceBreach:
    """The boat (her position propagated to now) past a fence zone's margin line.

    Watched while FENCE_ENABLE is set and a valid fence is uploaded. Without a position
    the fence cannot be judged: its last verdict stands (a breach does not clear because
    the GPS went out), and the position failsafe speaks for the rest.
    """

    name = "Fence"
    sensor_bit = mavlink.MAV_SYS_STATUS_GEOFENCE

    def __init__(self, nav: Navigation, params: ParamStore, missions: MissionStore,
                 warn: Callable[[str], None]) -> None:
        self.nav, self.params, self.missions, self.warn = nav, params, missions, warn
        self._items: list[MissionItem] | None = None
        self.fence: Fence | None = None
        self._verdict: str | None = None

    def _refresh(self) -> None:
        items = self.missions.get(MissionType.FENCE)
        if items == self._items:
            return
        self._items = items
        self._verdict = None
        try:
            self.fence = Fence.from_items(items)
        except FenceError as e:
            self.fence = None
            self.warn(f"Fence not enforced: {e}")

    def monitored(self) -> bool:
        if not self.params.get("FENCE_ENABLE"):
            return False
        self._refresh()
        return self.fence is not None

    def check(self, now_s: float) -> str | None:
        if self.fence is None:
            return None
        state = self.nav.state(now_s)
        if state is None or not self.nav.has_position(now_s):
            return self._verdict
        lat, lon = self.nav.to_lat_lon(state.north_m, state.east_m)
        breach = self.fence.breach(lat, lon, self.params.get("FENCE_MARGIN"))
        self._verdict = None if breach is None else breach.describe()
        return self._verdict

    def action(self) -> Action:
        return Action(self.params.get("FENCE_ACTION"))

    def timeout_s(self) -> float:
        return self.params.get("FENCE_TIMEOUT")
