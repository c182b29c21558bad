"""MANUAL mode's outer loop: the pilot's sticks, straight to the mixer.

Sticks count only if they arrived after the mode was entered and within
MANUAL_TIMEOUT: a MANUAL_CONTROL sent before (say, while the boat was in HOLD) is
never applied on entering MANUAL, and a silent pilot stops the thrusters.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.navigation import BodyState
from companion.setpoints import STOP, Setpoint, SurgeYaw


@dataclass(frozen=True)
class Sticks:
    surge: float
    yaw: float
    time_s: float


class ManualLoop:
    def __init__(self, entered_s: float, timeout_s: float) -> None:
        self.entered_s = entered_s
        self.timeout_s = timeout_s
        self.sticks: Sticks | None = None

    def move(self, sticks: Sticks) -> None:
        """New sticks from the pilot."""
        if sticks.time_s >= self.entered_s:
            self.sticks = sticks

    def setpoint(self, now_s: float) -> Setpoint:
        s = self.sticks
        if s is None or now_s - s.time_s > self.timeout_s:
            return STOP
        return SurgeYaw(s.surge, s.yaw)

    def update(self, nav: BodyState) -> Setpoint:
        return self.setpoint(nav.time_s)
