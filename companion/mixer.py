"""Differential-thrust mixer: surge and yaw demands to left and right thrusters."""

from __future__ import annotations

from params import ParamDef, ParamType

PARAMS = (
    ParamDef("MOT_THR_MAX", ParamType.REAL32, 100.0, 10.0, 100.0, "%",
             "Ceiling on each thruster's demand."),
)


def mix_differential(surge: float, yaw: float, limit: float = 1.0) -> tuple[float, float]:
    """Left/right demands in [-limit, limit]; yaw keeps priority when they saturate.

    A positive yaw turns to starboard, so the left (port) thruster pushes harder.
    """
    yaw = max(-limit, min(limit, yaw))
    headroom = limit - abs(yaw)
    surge = max(-headroom, min(headroom, surge))
    return surge + yaw, surge - yaw
