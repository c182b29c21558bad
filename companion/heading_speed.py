"""Inner loop: heading and speed setpoints to normalised surge and yaw demands.

Heading is a PD loop on the wrapped heading error, damped by the gyro's yaw rate;
speed is feed-forward from the cruise speed plus proportional and integral terms,
the integral being what holds the speed against a headwind or a current. The
disturbance compensator of the paper's Alg. 2 joins this loop in a later issue.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.geo import wrap_pi
from params import ParamDef, ParamType

PARAMS = (
    ParamDef("ATC_HDG_P", ParamType.REAL32, 1.2, 0.0, 10.0, "",
             "Yaw demand per radian of heading error."),
    ParamDef("ATC_HDG_D", ParamType.REAL32, 0.5, 0.0, 10.0, "s/rad",
             "Yaw demand per rad/s of yaw rate (damping)."),
    ParamDef("ATC_SPD_FF", ParamType.REAL32, 0.45, 0.0, 2.0, "",
             "Surge demand per m/s of speed setpoint (feed-forward)."),
    ParamDef("ATC_SPD_P", ParamType.REAL32, 0.4, 0.0, 5.0, "",
             "Surge demand per m/s of speed error."),
    ParamDef("ATC_SPD_I", ParamType.REAL32, 0.2, 0.0, 5.0, "1/s",
             "Surge demand per second per m/s of speed error (integral)."),
    ParamDef("ATC_TURN_ANG", ParamType.REAL32, 60.0, 5.0, 180.0, "deg",
             "Heading error above which the boat turns in place before driving on."),
)


@dataclass(frozen=True)
class HeadingSpeedGains:
    heading_p: float
    heading_d: float
    speed_ff: float
    speed_p: float
    turn_in_place_rad: float
    speed_i: float = 0.0


@dataclass(frozen=True)
class SurgeYawDemand:
    surge: float
    """-1..1, positive ahead."""
    yaw: float
    """-1..1, positive turns clockwise (to starboard)."""


class HeadingSpeedController:
    """Heading PD and speed PI+FF; the speed integral is the loop's only state."""

    INTEGRAL_LIMITS = (-0.3, 0.8)

    def __init__(self) -> None:
        self.speed_integral = 0.0

    def reset(self) -> None:
        self.speed_integral = 0.0

    def update(self, heading_sp_rad: float, speed_sp_m_s: float, heading_rad: float,
               yaw_rate_rad_s: float, speed_m_s: float, gains: HeadingSpeedGains,
               dt_s: float) -> SurgeYawDemand:
        error = wrap_pi(heading_sp_rad - heading_rad)
        yaw = gains.heading_p * error - gains.heading_d * yaw_rate_rad_s
        speed_error = speed_sp_m_s - speed_m_s
        surge = (gains.speed_ff * speed_sp_m_s + gains.speed_p * speed_error
                 + self.speed_integral)
        turning = abs(error) > gains.turn_in_place_rad
        # Integrate only while driving on and not saturated (anti-windup).
        if not turning and -1.0 < surge < 1.0:
            lo, hi = self.INTEGRAL_LIMITS
            self.speed_integral = min(hi, max(lo, self.speed_integral
                                              + gains.speed_i * speed_error * dt_s))
        # Far off heading: turn (nearly) in place so the boat does not sweep wide arcs.
        if turning:
            surge *= 0.2
        return SurgeYawDemand(_clip(surge), _clip(yaw))


def heading_speed_demand(
    heading_sp_rad: float, speed_sp_m_s: float, heading_rad: float, yaw_rate_rad_s: float,
    speed_m_s: float, gains: HeadingSpeedGains,
) -> SurgeYawDemand:
    """One step of the loop with no integral state (for tests and one-shot use)."""
    return HeadingSpeedController().update(heading_sp_rad, speed_sp_m_s, heading_rad,
                                           yaw_rate_rad_s, speed_m_s, gains, 0.0)


def _clip(x: float, lo: float = -1.0, hi: float = 1.0) -> float:
    return lo if x < lo else hi if x > hi else x
