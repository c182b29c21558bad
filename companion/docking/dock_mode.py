"""DOCK: approach another boat on its GPS reports, acquire it, servo into contact.

The outer loop of the DOCK mode (paper Fig. 7): `LoopSwitch` chooses between loop B,
line-of-sight guidance (`guidance.LineOfSight`) towards the partner's last heard
GLOBAL_POSITION_INT, and loop A, the visual servo on the vision report (IBVS, Eq. 7,
the PID baseline, or SARSA(λ) learning on line, `sarsa_servo`; `DOCK_LAW`). The inner
loop is the cascade's, unchanged. The dock
ends in contact (the hull's contact reading, through the boards seam) or aborts on
`DOCK_TIMEOUT` or on the target unseen for `DOCK_ABORT_S` once it had been acquired and
its position reports stale as well (while they are fresh loop B flies on them);
the mode then goes to HOLD and the reason is said (`Autopilot._on_dock_end`).

Speed in loop A is the servo's depth law, u = λ (Z − Z_d) (DOCK_IBVS_GAIN), but never
below DOCK_SPD_TOUCH while the target is ahead, and at most DOCK_SPD_TOUCH once the target,
last ranged within `TOUCH_RANGE_M`, is no longer ranged: inside 1–1.6 m the partner fills
or leaves the frame, or the tracker lets it go, and the last metre is flown blind on the
last command. Measured (river, 12 seeds, PID; `corral experiment docking` trials):

| λ 1/s | touch m/s | median s | p90 s | contact m/s (median / max) |
|---|---|---|---|---|
| 0.5 | — | 5.34 | 5.99 | 0.34 / 0.61 (the old defaults) |
| 0.6 | — | 4.68 | 5.22 | 0.45 / 0.82 |
| 1.0 | — | 3.84 | 4.34 | 0.93 / 1.05 (the blind last metre at full speed) |
| 1.0 | 0.3 | 4.72 | 5.13 | 0.36 / 0.64 |
| 1.0 | 0.4 | 4.50 | 4.93 | 0.43 / 0.65 (the defaults) |
| 1.0 | 0.5 | 4.31 | 4.64 | 0.56 / 0.73 |

Progress as the command protocol reports it: 0–24 approach (by distance closed),
25 acquired (loop A), 50–99 servo (by range closed), 100 contact.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from companion.camera import CameraConfig
from companion.docking.ibvs import (
    IbvsGains,
    depth_m,
    heading_speed_setpoint,
    normalised,
    servo_from_pixels,
)
from companion.docking.loop_switch import Loop, LoopSwitch, SwitchConfig
from companion.docking.partners import Partners
from companion.docking.pid_servo import PidGains, PidServo
from companion.docking.sarsa_servo import DockLearning, SarsaServo
from companion.guidance import LineOfSight
from companion.navigation import BodyState, Navigation
from companion.setpoints import STOP, HeadingSpeed, Setpoint
from companion.vision.pipeline import TargetReport
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("DOCK_TIMEOUT", ParamType.REAL32, 60.0, 1.0, 600.0, "s",
             "Docking: abort to HOLD when no contact this long after the dock command."),
    ParamDef("DOCK_ABORT_S", ParamType.REAL32, 5.0, 0.5, 60.0, "s",
             "Docking: abort to HOLD when the acquired target is unseen this long and its "
             "own position reports are stale too (DOCK_GPS_STALE); while they are fresh, "
             "loop B steers on them."),
    ParamDef("DOCK_LAW", ParamType.INT32, 0, 0, 2, "",
             "Docking: the visual servo of loop A.",
             values=((0, "IBVS"), (1, "PID"), (2, "SARSA"))),
    ParamDef("DOCK_SPD_TOUCH", ParamType.REAL32, 0.4, 0.0, 1.0, "m/s",
             "Docking: loop A's surge is never below this, and the last metre (too near to "
             "range) at no more than this (0: the servo's own surge throughout)."),
    ParamDef("DOCK_GPS_STALE", ParamType.REAL32, 3.0, 0.2, 30.0, "s",
             "Docking: loop B stops when the partner's position is older than this."),
)

LAW_IBVS, LAW_PID, LAW_SARSA = 0, 1, 2
RELEG_M = 0.5  # loop B draws a new leg when the partner has moved this far
TOUCH_RANGE_M = 2.0  # DOCK_SPD_TOUCH caps the blind approach after a sighting this near


@dataclass(frozen=True)
class DockEnd:
    success: bool
    reason: str
    time_s: float


class DockLoop:
    """One dock with system `partner`, from the command to contact or abort."""

    def __init__(self, partner: int, timeout_s: float, now_s: float, nav: Navigation,
                 params: ParamStore, partners: Partners, cruise_m_s: Callable[[], float],
                 vision: Callable[[], TargetReport], touching: Callable[[], bool],
                 learning: DockLearning | None = None) -> None:
        """`learning`: the SARSA table kept between docks (DOCK_LAW 2); a fresh H without."""
        self.partner = partner
        self.started_s = now_s
        self.deadline_s = now_s + timeout_s
        self.nav = nav
        self.params = params
        self.partners = partners
        self.cruise_m_s = cruise_m_s
        self.vision = vision
        self.touching = touching
        self.switch = LoopSwitch(SwitchConfig.from_params(params))
        self.camera = CameraConfig.from_params(params)
        self.ibvs = IbvsGains.from_params(params)
        self.pid = PidServo(PidGains.from_params(params), self.ibvs)
        self.touch_m_s = params.get("DOCK_SPD_TOUCH")
        self.law = int(params.get("DOCK_LAW"))  # fixed for the dock: a learner mid-dock stays
        self.sarsa = (SarsaServo(params, self.ibvs, learning or DockLearning())
                      if self.law == LAW_SARSA else None)
        self.seen_px: list[tuple[float, float]] = []
        """(capture time, horizontal centroid error) of each fresh report loop A used."""
        self._end: DockEnd | None = None
        self.progress = 0
        self.acquired = False
        self._leg: LineOfSight | None = None
        self._leg_end: tuple[float, float] | None = None
        self._start_m: float | None = None
        self._acq_range_m: float | None = None
        self._range_m: float | None = None  # the last range loop A used
        self._last_seen_s: float | None = None
        self._last: Setpoint = STOP

    @property
    def end(self) -> DockEnd | None:
        """How the dock ended (None: under way). Setting it ends the dock, whoever ends it
        (contact here, a cancel or another mode in the autopilot): the learner's episode
        ends with it and its table is kept."""
        return self._end

    @end.setter
    def end(self, value: DockEnd | None) -> None:
        first = self._end is None and value is not None
        self._end = value
        if first and self.sarsa is not None:
            assert value is not None
            self.sarsa.finish(value.success)

    def update(self, state: BodyState) -> Setpoint:
        now = state.time_s
        if self.end is not None:
            return STOP
        if self.touching():
            self.progress = 100
            return self._finish(True, f"Dock: contact with {self.partner} after "
                                      f"{now - self.started_s:.1f} s", now)
        if now >= self.deadline_s:
            return self._finish(False, f"Dock: timeout, no contact with {self.partner}", now)
        report = self.vision()
        loop = self.switch.update(report, now)
        if self.switch.last_seen_s is not None:
            self._last_seen_s = self.switch.last_seen_s
        if loop is Loop.VISION:
            self.acquired = True
        if self.acquired and (self._last_seen_s is None
                              or now - self._last_seen_s > self.params.get("DOCK_ABORT_S")) \
                and not self._partner_reported(now):
            # Unseen, and its own reports stale: nothing left to steer by. While they are
            # fresh loop B flies on them: at the ring's closing dock the holder, pulled
            # about by her boom, kept turning her transom away, and the closer, 1-2 m off,
            # aborted on the camera alone (4 of 7 river seeds failed the ring so).
            return self._finish(False, f"Dock: target {self.partner} lost", now)
        if loop is Loop.VISION:
            return self._servo(report, state)
        if self.sarsa is not None and self.acquired:
            self.sarsa.lost()  # loop A handed back to B: a break for the learner
        return self._approach(state)

    def _partner_reported(self, now_s: float) -> bool:
        fix = self.partners.position(self.partner)
        return fix is not None and fix.age_s(now_s) <= self.params.get("DOCK_GPS_STALE")

    def _approach(self, state: BodyState) -> Setpoint:
        fix = self.partners.position(self.partner)
        if fix is None or not self._partner_reported(state.time_s):
            self._last = STOP
            return STOP  # nothing fresh to steer to: wait (the timeout bounds the wait)
        end = self.nav.to_ne_m(fix.lat_deg, fix.lon_deg)
        here = (state.north_m, state.east_m)
        if self._leg is None or self._leg_end is None or math.dist(end, self._leg_end) > RELEG_M:
            self._leg = LineOfSight(here, end, self.params, self.cruise_m_s)
            self._leg_end = end
        distance = math.dist(here, end)
        if self._start_m is None:
            self._start_m = max(distance, 1e-3)
        if not self.acquired:
            self.progress = max(self.progress, min(24, int(24 * (1 - distance / self._start_m))))
        self._last = self._leg.update(state)
        return self._last

    def _servo(self, report: TargetReport, state: BodyState) -> Setpoint:
        fresh = report.found and report.age_s(state.time_s) <= self.switch.cfg.stale_s
        if not fresh or report.centroid_px is None or report.range_m is None:
            if (self.touch_m_s > 0 and self._range_m is not None
                    and self._range_m <= TOUCH_RANGE_M and isinstance(self._last, HeadingSpeed)):
                # last ranged within TOUCH_RANGE_M and now unranged (the hull fills or leaves
                # the frame, or the tracker let go): the last metre, blind, at the touch speed
                self._last = HeadingSpeed(self._last.heading_rad,
                                          min(self._last.surge_m_s, self.touch_m_s))
            return self._last  # between sightings: hold the last servo command
        u_px, v_px = report.centroid_px
        self._range_m = report.range_m
        if self._acq_range_m is None:
            self._acq_range_m = max(report.range_m - self.ibvs.standoff_m, 1e-3)
        closed = 1 - (report.range_m - self.ibvs.standoff_m) / self._acq_range_m
        self.progress = max(self.progress, 25 if closed <= 0 else 50 + min(49, int(49 * closed)))
        error_px = u_px - self.camera.width_px / 2
        if not self.seen_px or report.capture_s > self.seen_px[-1][0]:
            self.seen_px.append((report.capture_s, error_px))
        if self.law in (LAW_PID, LAW_SARSA):
            x, y = normalised(u_px, v_px, self.camera)
            z_m = depth_m(report.range_m, x, y)
            cmd = (self.pid.update(x, z_m, report.capture_s) if self.sarsa is None
                   else self.sarsa.update(error_px, z_m, report.capture_s))
            self._last = heading_speed_setpoint(cmd, state.heading_rad, self.ibvs)
        else:
            self._last = servo_from_pixels(u_px, v_px, report.range_m, state.heading_rad,
                                           self.ibvs, self.camera)
        if self.touch_m_s > 0 and isinstance(self._last, HeadingSpeed):
            # never slower than the touch speed ahead: the dock ends in contact
            self._last = HeadingSpeed(self._last.heading_rad,
                                      max(self._last.surge_m_s, self.touch_m_s))
        return self._last

    def _finish(self, success: bool, reason: str, now_s: float) -> Setpoint:
        self.end = DockEnd(success, reason, now_s)
        self._last = STOP
        return STOP
