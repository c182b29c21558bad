"""The two-loop switching architecture (the paper's §4.2, Fig. 7): which outer loop steers.

The inner loop is always on. Outer loop B (GPS guidance towards the partner's reported
position) steers while the boat is far; outer loop A (the visual servo) takes over
when the target is seen, fresh and within `DOCK_ACQ_RANGE`, and hands back to B when
no fresh sighting has come for longer than `DOCK_LOST_S`. A state machine with no
I/O and no clock of its own: the caller passes the vision report and the time. Every
switch is logged and kept (`switches`) so the mode can report it.
"""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

from companion.vision.pipeline import TargetReport
from params import ParamDef, ParamStore, ParamType

log = logging.getLogger("corral.docking.switch")

PARAMS = (
    ParamDef("DOCK_ACQ_RANGE", ParamType.REAL32, 5.0, 0.5, 50.0, "m",
             "Docking: the visual servo (loop A) takes over when the target is seen nearer."),
    ParamDef("DOCK_LOST_S", ParamType.REAL32, 1.5, 0.0, 30.0, "s",
             "Docking: back to GPS guidance (loop B) when the target is unseen this long."),
    ParamDef("DOCK_STALE_S", ParamType.REAL32, 0.5, 0.01, 5.0, "s",
             "Docking: a vision report older than this counts as no sighting."),
)


class Loop(enum.Enum):
    GPS = "B"
    VISION = "A"


@dataclass(frozen=True)
class SwitchEvent:
    time_s: float
    to: Loop
    reason: str


@dataclass(frozen=True)
class SwitchConfig:
    acquire_range_m: float = 5.0
    lost_s: float = 1.5
    stale_s: float = 0.5

    @staticmethod
    def from_params(p: ParamStore) -> SwitchConfig:
        return SwitchConfig(p.get("DOCK_ACQ_RANGE"), p.get("DOCK_LOST_S"), p.get("DOCK_STALE_S"))


class LoopSwitch:
    def __init__(self, cfg: SwitchConfig) -> None:
        self.cfg = cfg
        self.loop = Loop.GPS
        self.last_seen_s: float | None = None
        self.switches: list[SwitchEvent] = []

    def _sighting(self, report: TargetReport, now_s: float) -> bool:
        return report.found and report.age_s(now_s) <= self.cfg.stale_s

    def update(self, report: TargetReport, now_s: float) -> Loop:
        """The loop that steers now, given the latest vision report."""
        seen = self._sighting(report, now_s)
        if seen:
            self.last_seen_s = report.capture_s
        if self.loop is Loop.GPS:
            if seen and report.range_m is not None and report.range_m <= self.cfg.acquire_range_m:
                self._switch(now_s, Loop.VISION,
                             f"target seen at {report.range_m:.1f} m "
                             f"(≤ {self.cfg.acquire_range_m:g} m)")
        elif self.last_seen_s is None or now_s - self.last_seen_s > self.cfg.lost_s:
            self._switch(now_s, Loop.GPS, f"target unseen for more than {self.cfg.lost_s:g} s")
        return self.loop

    def _switch(self, now_s: float, to: Loop, reason: str) -> None:
        self.loop = to
        self.switches.append(SwitchEvent(now_s, to, reason))
        log.info("docking: outer loop %s at %.2f s: %s", to.value, now_s, reason)
