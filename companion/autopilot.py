"""The vehicle: arming, modes, home, and the wiring of the control cascade.

The cascade is the paper's Fig. 7, one module per block: `navigation` (the signed
body-frame state), one outer loop chosen by `mode_manager` for the mode (way-point
guidance, station keeping, the pilot's sticks), the inner loop (`heading_speed`)
and the `mixer`. `loop_tasks()` binds the loop-rate table to the methods that run
them, for a runtime to schedule; `step()` runs whichever are due on the autopilot's
own clock. Commands from any GCS arrive as method calls that return an `Outcome`
(accepted, or refused with a reason), and what happened is published as `events`
for the MAVLink bridge to send.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from companion import mixer
from companion.boards import Boards, ContactReading, SupervisedBoards
from companion.chain_steps import (
    ChainConfig,
    ChainContext,
    ChainSteps,
    DockOrder,
    DockReport,
    PeerChain,
    StartAnswer,
)
from companion.clock import Clock
from companion.compensator import Compensator, CompensatorGains
from companion.disturbance import DisturbanceEstimator, Health
from companion.docking.dock_mode import DockEnd, DockLoop
from companion.docking.loop_switch import Loop
from companion.docking.partners import Partners
from companion.docking.sarsa_servo import DockLearning
from companion.failsafe import Failsafes
from companion.geo import LocalFrame
from companion.heading_speed import HeadingSpeedController, HeadingSpeedGains
from companion.limits import SPEED_MAX_M_S
from companion.loop_rates import (
    FAILSAFE,
    GUIDANCE,
    INNER_LOOP,
    SENSOR_READ,
    VISUAL_SERVO,
    LoopRate,
    Schedule,
)
from companion.manual import Sticks
from companion.mission_executor import (
    CurrentChanged,
    HomeRequested,
    ItemReached,
    MissionExecutor,
    MissionFailed,
    MissionFinished,
    SpeedChanged,
    StepNotice,
)
from companion.mode_manager import ModeManager
from companion.modes import Mode
from companion.navigation import BodyState, Navigation
from companion.setpoints import STOP, HeadingSpeed, Setpoint
from companion.target_loops import Arrived, OuterLoopEvent
from companion.vision.pipeline import NOT_YET
from mission.items import MissionItem, MissionType
from mission.store import MissionStore
from params import ParamDef, ParamStore, ParamType

if TYPE_CHECKING:
    from companion.vision.pipeline import VisionPipeline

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


# MAV_SEVERITY from the wire library, under its names without the prefix; the numbers
# are pymavlink's, never copied here.
Severity = IntEnum("Severity", {  # type: ignore[misc]
    e.name.removeprefix("MAV_SEVERITY_"): value
    for value, e in mavlink.enums["MAV_SEVERITY"].items()
    if not e.name.endswith("_ENUM_END")
})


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
        self.supervised = boards if isinstance(boards, SupervisedBoards) else None
        """The boards, when they watch their own bus (CAN): notices become STATUSTEXT."""
        self.clock = clock
        self.missions = missions
        self.home_is_item_zero = home_is_item_zero
        self.nav = Navigation()
        self.armed = False
        self.home: tuple[float, float] | None = None
        self.events: deque[AutopilotEvent] = deque()
        self.thrust: tuple[float, float] = (0.0, 0.0)
        self.setpoint: Setpoint = STOP
        self.vision: VisionPipeline | None = None
        """The camera's target pipeline (`companion.vision`), when the boat has one."""
        self.partners = Partners()
        """Other boats' positions as heard over MAVLink (the bridge fills it)."""
        self.contact: ContactReading | None = None
        """The hull's contact switch, as last read."""
        self.dock_loop: DockLoop | None = None
        """The dock in progress or last ended (DOCK mode), for the dock command's ACKs."""
        self.dock_learning = DockLearning()
        """What SARSA(λ) docks have learned (DOCK_LAW 2); its file is set by the runtime."""
        self.chain_peers = PeerChain()
        """Other boats' CORRAL_CHAIN_STATUS as heard over MAVLink (the bridge fills it)."""
        self.chain_dock: DockLoop | None = None
        """The dock a chain step ordered (AUTO), and the order it runs for."""
        self._chain_order = 0
        self.cruise_speed_m_s: float = params.get("WP_SPEED")
        self.executor = self._new_executor()
        self.modes = ModeManager(self.nav, params, lambda: self.cruise_speed_m_s,
                                 lambda: self.home, self._on_loop_event, self._fly_chain_dock)
        self._inner = HeadingSpeedController()
        self.disturbance = DisturbanceEstimator(params)
        self.compensator = Compensator()
        self.disturbance_health = Health.STARTING
        """The filter's health as the inner loop last found it (telemetry's view)."""
        self._motor_test: MotorTest | None = None
        self.failsafes = Failsafes(self)
        self._tasks = self.loop_tasks()
        self._schedule = Schedule(tuple(rate for rate, _ in self._tasks))
        params.on_change(self._on_param_change)

    @property
    def mode(self) -> Mode:
        return self.modes.mode

    # ----------------------------------------------------------------- loops
    def loop_tasks(self) -> tuple[tuple[LoopRate, Callable[[], None]], ...]:
        """The loop-rate table bound to the methods that run it, in the order of a tick."""
        return ((SENSOR_READ, self.read_sensors), (FAILSAFE, self.failsafes.update),
                (GUIDANCE, self.outer_loop), (VISUAL_SERVO, self.servo_loop),
                (INNER_LOOP, self.inner_loop))

    def step(self) -> None:
        """Run every loop that is due on the autopilot's clock."""
        now = self.clock.now_s()
        for rate, task in self._tasks:
            if self._schedule.due(rate.name, now):
                task()

    def read_sensors(self) -> None:
        frame = self.boards.read()
        self.nav.update(frame)
        est = self.disturbance
        for sample in frame.imu:  # taken under the thrust commanded before this read
            est.imu(sample, self.thrust, self.nav.heading_at(sample.time_s))
        for fix in frame.gps:
            est.gps(fix)
        for reading in frame.compass:
            est.compass(reading.time_s, reading.heading_rad)
        if frame.contact:
            self.contact = frame.contact[-1]
        if self.supervised is not None:
            for notice in self.supervised.notices():
                self.say(Severity[notice.severity], notice.text)
        if self.home is None and self.nav.has_position(self.clock.now_s()):
            self.home = self.nav.position()
            self.events.append(HomeChanged(*self.home))
            self.say(Severity.INFO, "Home set to first GPS fix")

    def outer_loop(self) -> None:
        """The active mode's outer loop: a fresh setpoint for the inner loop."""
        now = self.clock.now_s()
        self.setpoint = self.modes.setpoint(self.nav.state(now), now)
        dock = self.dock_loop
        if self.mode is Mode.DOCK and dock is not None and dock.end is not None:
            self.say(Severity.INFO if dock.end.success else Severity.WARNING, dock.end.reason)
            self.set_mode(Mode.HOLD)

    def servo_loop(self) -> None:
        """A dock's outer loop again at the visual servo's rate (the GPS loop runs at 2 Hz):
        DOCK's, or the one a chain step runs in AUTO."""
        chain = self.executor.chain
        if self.mode is Mode.DOCK or (self.mode is Mode.AUTO and chain is not None
                                      and chain.docking):
            self.outer_loop()

    def inner_loop(self) -> None:
        """Setpoint to thrust: the heading/speed loop (or the sticks) through the mixer."""
        now = self.clock.now_s()
        limit = self.params.get("MOT_THR_MAX") / 100.0
        left = right = 0.0
        if self._motor_test is not None:
            if now >= self._motor_test.until_s:
                self._motor_test = None
                self.say(Severity.INFO, "Motor test finished")
            else:
                mt = self._motor_test
                left = mt.demand if mt.motor in (0, 1) else 0.0
                right = mt.demand if mt.motor in (0, 2) else 0.0
        elif self.armed:
            demand = self.setpoint
            if isinstance(demand, HeadingSpeed):
                state = self.nav.state(now)
                if state is None or not self.nav.fresh(now)["compass"]:
                    demand = STOP
                    self._inner.reset()  # resume from rest, not from an outage-long dt
                else:
                    demand = self._inner.update(self._compensated(demand, now, state), state,
                                                self._gains())
            left, right = mixer.mix_differential(demand.surge, demand.yaw, limit)
        if not (self.armed and isinstance(self.setpoint, HeadingSpeed)):
            self._inner.reset()  # not steering: start afresh next time
        self.thrust = (left, right)
        self.boards.command_thrusters(left, right)

    def _compensated(self, target: HeadingSpeed, now: float, state: BodyState) -> HeadingSpeed:
        """Alg. 2's inner controller on the outer loop's setpoint, while the IMU filter
        is healthy and DIST_ENABLE is on; the outer loop's own setpoint otherwise."""
        health = self.disturbance.health(now)
        gains = CompensatorGains.from_params(self.params)
        if health is not self.disturbance_health:
            if health is Health.OK:
                self.say(Severity.INFO, "Disturbance filter healthy"
                         + (": compensator on" if gains.enabled else ""))
            elif health is not Health.STARTING:
                self.say(Severity.WARNING, f"Disturbance filter: {health.value}"
                         + (", compensator off" if gains.enabled else ""))
            self.disturbance_health = health
        if health is not Health.OK or not gains.enabled:
            self.compensator.reset()
            return target
        return self.compensator.adjust(target, self.disturbance.disturbance_m_s2, now, gains,
                                       state.heading_rad)

    def _gains(self) -> HeadingSpeedGains:
        return HeadingSpeedGains.from_params(self.params)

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
        reasons.extend(self.failsafes.arming_failures())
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
        if self.mode.is_autonomous and self.mode is not Mode.DOCK:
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
        if mode.is_autonomous and not self.nav.has_position(self.clock.now_s()):
            return failed(f"{mode.name} needs a GPS position")
        if mode is Mode.AUTO and not self.executor.has_items:
            return failed("AUTO needs a mission")
        if mode is Mode.RTL and self.home is None:
            return failed("RTL needs a home position")
        if mode is Mode.DOCK and self.mode is not Mode.DOCK:
            return failed("DOCK needs a dock command (USER_1)")
        changed = mode is not self.mode
        self._enter(mode)
        if changed:
            self.say(Severity.INFO, f"Mode {mode.name}")
        return ACCEPTED

    def _enter(self, mode: Mode) -> None:
        """A fresh outer loop for `mode`, flown at once rather than at its next tick."""
        dock = self.dock_loop
        if dock is not None and dock.end is None and mode is not Mode.DOCK:
            dock.end = DockEnd(False, f"Dock: ended by {mode.name}", self.clock.now_s())
        self.modes.enter(mode, self.clock.now_s(), self.executor)
        if mode is Mode.DOCK and dock is not None and dock.end is None:
            self.modes.loop = dock
        self.outer_loop()

    def start_mission(self, first: int | None = None) -> Outcome:
        if not self.executor.has_items:
            return failed("no mission")
        if first is None and self.executor.failed is not None:  # try the failed step again
            self.executor.set_current(self.executor.current)
            self.events.append(CurrentChanged(self.executor.current))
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
        if not self.nav.has_position(self.clock.now_s()):
            return failed("go to needs a GPS position")
        if self.mode is not Mode.GUIDED:
            outcome = self.set_mode(Mode.GUIDED)
            if not outcome.accepted:
                return outcome
        self.modes.go_to(lat_deg, lon_deg)
        self.outer_loop()
        return ACCEPTED

    def dock(self, partner: int, timeout_s: float) -> Outcome:
        """DOCK with system `partner`: approach, acquire, servo, contact (`DockLoop`)."""
        now = self.clock.now_s()
        if not self.nav.has_position(now):
            return failed("dock needs a GPS position")
        if self.partners.position(partner) is None:
            return denied(f"dock: system {partner} not heard")
        if self.dock_loop is not None and self.dock_loop.end is None:
            self.dock_loop.end = DockEnd(False, "Dock: replaced by a new dock", now)
        self.dock_loop = self._new_dock_loop(partner, timeout_s, now)
        changed = self.mode is not Mode.DOCK
        self.modes.mode = Mode.DOCK  # so that _enter keeps the new loop
        self._enter(Mode.DOCK)
        if changed:
            self.say(Severity.INFO, f"Mode DOCK with system {partner}")
        return ACCEPTED

    def _new_dock_loop(self, partner: int, timeout_s: float, now_s: float) -> DockLoop:
        """A dock with `partner`, the camera turned to its marker (`VisionPipeline.aim`)."""
        if self.vision is not None:
            self.vision.aim(partner)
        return DockLoop(
            partner, timeout_s, now_s, self.nav, self.params, self.partners,
            lambda: self.cruise_speed_m_s,
            lambda: self.vision.report if self.vision is not None else NOT_YET,
            lambda: self.contact is not None and self.contact.touching, self.dock_learning)

    def _fly_chain_dock(self, order: DockOrder, state: BodyState) -> Setpoint:
        """AUTO's dock for a chain step: one `DockLoop` per order (a resumed step orders
        afresh), reported back to the step through `_chain_dock_report`."""
        if self.chain_dock is None or order.order != self._chain_order:
            self.chain_dock = self._new_dock_loop(order.partner, order.timeout_s,
                                                  state.time_s)
            self._chain_order = order.order
        return self.chain_dock.update(state)

    def _chain_dock_report(self) -> DockReport | None:
        dock = self.chain_dock
        if dock is None:
            return None
        return DockReport(self._chain_order, dock.progress, dock.switch.loop is Loop.VISION,
                          dock.end)

    def start_formation(self, formation_id: int) -> StartAnswer:
        """The station's chain-formation start (COMMAND_LONG 31100), for this boat."""
        ex = self.executor
        if ex.chain is None or not ex.has_items:
            return StartAnswer.NOT_OURS
        item = ex.items[ex.current] if ex.current < len(ex.items) and not ex.finished \
            and ex.failed is None else None
        return ex.chain.start_formation(formation_id, item,
                                        self.mode is Mode.AUTO and self.armed, ex.items)

    def active_dock(self) -> DockLoop | None:
        """The dock being flown now: DOCK mode's, or a chain step's in AUTO; else None."""
        for mode, dock in ((Mode.DOCK, self.dock_loop), (Mode.AUTO, self.chain_dock)):
            if self.mode is mode and dock is not None and dock.end is None:
                return dock
        return None

    def cancel_dock(self) -> bool:
        """Stop the dock in progress (COMMAND_CANCEL): HOLD. False when there is none."""
        dock = self.dock_loop
        if dock is None or dock.end is not None:
            return False
        dock.end = DockEnd(False, "Dock: cancelled", self.clock.now_s())
        self.set_mode(Mode.HOLD)
        self.say(Severity.INFO, "Dock cancelled: HOLD")
        return True

    def set_speed(self, speed_m_s: float) -> Outcome:
        if not 0 < speed_m_s <= SPEED_MAX_M_S:
            return denied(f"speed {speed_m_s:g} m/s outside 0..{SPEED_MAX_M_S:g}")
        self.cruise_speed_m_s = speed_m_s
        return ACCEPTED

    def set_home(self, lat_deg: float | None = None, lon_deg: float | None = None) -> Outcome:
        if lat_deg is None or lon_deg is None:
            if not self.nav.has_position(self.clock.now_s()):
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
        """Sticks from the pilot; MANUAL flies only those sent since it was entered."""
        if self.modes.manual is None:
            return
        self.modes.manual.move(Sticks(max(-1.0, min(1.0, surge)), max(-1.0, min(1.0, yaw)),
                                      self.clock.now_s()))
        self.outer_loop()

    def mission_replaced(self, mission_type: MissionType) -> None:
        """The stored list changed: restart the executor on the new mission."""
        if mission_type is not MissionType.MISSION:
            return
        self.executor = self._new_executor()
        self.events.append(CurrentChanged(self.executor.current))
        if self.mode is Mode.AUTO:
            has_position = self.nav.has_position(self.clock.now_s())
            self.set_mode(Mode.LOITER if has_position else Mode.HOLD)
            self.say(Severity.WARNING, "Mission changed while in AUTO: keeping station")

    # ------------------------------------------------------------- helpers
    def say(self, severity: Severity, text: str) -> None:
        self.events.append(StatusText(severity, text))

    def _new_executor(self) -> MissionExecutor:
        items: list[MissionItem] = self.missions.get(MissionType.MISSION)
        self.chain_dock = None  # a new executor numbers its dock orders afresh
        chain = ChainSteps(ChainContext(
            lambda: int(self.params.get("SYSID_THISMAV")), lambda: self.nav.yaw_rad,
            self.chain_peers, self.partners, self._chain_dock_report,
            lambda: ChainConfig.from_params(self.params)))
        return MissionExecutor(items, first_seq=1 if self.home_is_item_zero else 0,
                               chain=chain)

    def _on_loop_event(self, ev: OuterLoopEvent) -> None:
        if isinstance(ev, Arrived):
            self.say(Severity.INFO, f"{self.mode.name}: arrived, keeping station")
        elif isinstance(ev, ItemReached | CurrentChanged):
            self.events.append(ev)
        elif isinstance(ev, SpeedChanged):
            self.cruise_speed_m_s = ev.speed_m_s
        elif isinstance(ev, HomeRequested):
            self.set_home(ev.lat_deg, ev.lon_deg)
        elif isinstance(ev, MissionFinished):
            self.say(Severity.INFO, "Mission complete: keeping station")
        elif isinstance(ev, MissionFailed):
            self.say(Severity.WARNING, f"Chain: {ev.reason}")
        elif isinstance(ev, StepNotice):
            self.say(Severity.NOTICE, f"Chain: {ev.text}")  # not a failure (station.py)

    def _on_param_change(self, name: str, value: float) -> None:
        if name == "WP_SPEED":
            self.cruise_speed_m_s = value
        elif name.startswith("KF_"):
            self.disturbance.retune()

    def local_frame(self) -> LocalFrame | None:
        return LocalFrame(*self.home) if self.home else None

