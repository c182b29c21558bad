"""Missions the SITL tests fly, laid out around the simulator's origin."""

from __future__ import annotations

from companion.geo import LocalFrame
from mission import patterns
from mission.items import MissionItem
from sim.world import DEFAULT_ORIGIN

FRAME = LocalFrame(*DEFAULT_ORIGIN)


def lawnmower(count: int, east0_m: float = 0.0, leg_m: float = 6.0,
              with_speed: bool = True) -> list[MissionItem]:
    return patterns.lawnmower(FRAME, count, east0_m, leg_m, speed_m_s=1.0 if with_speed else None)
