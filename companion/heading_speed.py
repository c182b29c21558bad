"""Inner loop: a heading and signed surge setpoint to normalised surge and yaw demands.

Heading is a PD loop on the wrapped heading error, damped by the gyro's yaw rate.
Surge is feed-forward plus PI on the signed surge error e_u = u_d - u_w, with u_w the
surge through a first-order wave filter (`WAVE_FILTER_S`):

    I_k = I_(k-1) + K_i e_u,k Δt_k                (backward Euler, Δt_k measured)
    τ_u = K_ff u_d + K_p e_u,k + I_k

Δt_k is the time between the navigation states of two updates, never a nominal
period. Anti-windup: the integral stays inside `INTEGRAL_LIMITS`, does not move while
turning in place, and does not move further into a saturated or clipped output
(it may always move out of one).

Braking is the PI acting on u > u_d ≥ 0, and it is safe by design: thrust astern
(unless she is asked to go astern) needs the surge to say she still moves ahead by
more than `BRAKE_SIGMAS` of its uncertainty, u_lo = u - k σ_u > 0, and is never
more than stops her within one inner-loop period T:

    |τ_u| ≤ u_lo / (a_full T)                                      (brake limit)

with a_full the deceleration of full astern thrust, so the surge predicted after the
period, u_lo - a_full |τ_u| T, stays ≥ 0. While she moves astern towards a setpoint
ahead, reverse thrust would only speed her astern.
The disturbance compensator of the paper's Alg. 2 joins this loop in a later issue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import wrap_pi
from companion.loop_rates import INNER_LOOP
from companion.navigation import BodyState
from companion.setpoints import HeadingSpeed, SurgeYaw
from params import ParamDef, ParamStore, ParamType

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

BRAKE_SIGMAS = 2.0  # k: how surely she must be moving ahead to be braked
BRAKE_DECEL_FULL_M_S2 = 1.1
"""a_full: deceleration at full astern demand, from the hull's data sheet: 2 × 8.4 N
astern on 15 kg + 1.5 kg surge added mass is 1.02 m/s², and the hull's drag adds a
little. Thrust grows as the square of the demand, so a_full |τ_u| over-states what
a part demand does: the limit errs towards braking too little."""
WAVE_FILTER_S = 1.0
"""τ_w: the PI acts on the surge low-passed over about a wave period. A 1 m hull in a
chop surges back and forth by 0.1-0.3 m/s with each wave; the thrusters cannot follow
that, and a PI that tries, braking only in the forward half (see above), nets thrust
ahead and overshoots its station (the way an autopilot's wave filter keeps first-order
wave motion out of the loop, Fossen 2011, ch. 11). The brake's safety check uses the
surge as it is now."""
TURNING_SURGE_SHARE = 0.2  # turning in place keeps this share of the surge demand


@dataclass(frozen=True)
class HeadingSpeedGains:
    heading_p: float
    heading_d: float
    speed_ff: float
    speed_p: float
    turn_in_place_rad: float
    speed_i: float = 0.0
    surge_filter_s: float = 0.0
    """τ_w of the wave filter on the surge the PI acts on (0: none)."""

    @staticmethod
    def from_params(p: ParamStore) -> HeadingSpeedGains:
        return HeadingSpeedGains(p.get("ATC_HDG_P"), p.get("ATC_HDG_D"), p.get("ATC_SPD_FF"),
                                 p.get("ATC_SPD_P"), math.radians(p.get("ATC_TURN_ANG")),
                                 p.get("ATC_SPD_I"), WAVE_FILTER_S)


class HeadingSpeedController:
    """Heading PD and surge PI+FF; the integral and the last update's time are its state."""

    INTEGRAL_LIMITS = (-0.3, 0.8)

    def __init__(self) -> None:
        self.speed_integral = 0.0
        self._last_s: float | None = None
        self._surge_lf_m_s: float | None = None

    def reset(self) -> None:
        self.speed_integral = 0.0
        self._last_s = None
        self._surge_lf_m_s = None

    def update(self, sp: HeadingSpeed, nav: BodyState, gains: HeadingSpeedGains) -> SurgeYaw:
        dt = 0.0 if self._last_s is None else max(0.0, nav.time_s - self._last_s)
        self._last_s = nav.time_s
        error = wrap_pi(sp.heading_rad - nav.heading_rad)
        yaw = gains.heading_p * error - gains.heading_d * nav.yaw_rate_rad_s
        u_d, u = sp.surge_m_s, nav.surge_m_s
        u_lf = self._wave_filtered(u, dt, gains.surge_filter_s)
        e_u = u_d - u_lf
        lo, hi = self.INTEGRAL_LIMITS
        integral = min(hi, max(lo, self.speed_integral + gains.speed_i * e_u * dt))
        surge = gains.speed_ff * u_d + gains.speed_p * e_u + integral
        clipped = False
        if u_d >= 0 and surge < 0:
            most = brake_limit(u, nav.surge_sigma_m_s)
            if -surge > most:
                surge, clipped = -most, True
        turning = abs(error) > gains.turn_in_place_rad
        held_low = clipped or surge <= -1.0
        winding = (held_low and integral < self.speed_integral) or (
            surge >= 1.0 and integral > self.speed_integral)
        if not (turning or winding):
            self.speed_integral = integral
        # Far off heading: turn (nearly) in place so the boat does not sweep wide arcs.
        if turning:
            surge *= TURNING_SURGE_SHARE
        return SurgeYaw(_clip(surge), _clip(yaw))


    def _wave_filtered(self, u: float, dt: float, tau_s: float) -> float:
        """First-order low-pass, backward Euler: u_f += Δt / (τ_w + Δt) (u - u_f)."""
        if self._surge_lf_m_s is None or tau_s <= 0.0:
            self._surge_lf_m_s = u
        else:
            self._surge_lf_m_s += dt / (tau_s + dt) * (u - self._surge_lf_m_s)
        return self._surge_lf_m_s


def brake_limit(surge_m_s: float, sigma_m_s: float,
                period_s: float = INNER_LOOP.period_s) -> float:
    """The most astern demand that cannot reverse her within one period (brake limit)."""
    surely_ahead_m_s = surge_m_s - BRAKE_SIGMAS * sigma_m_s
    if not surely_ahead_m_s > 0:  # also when σ is unknown (inf) or nan
        return 0.0
    return min(1.0, surely_ahead_m_s / (BRAKE_DECEL_FULL_M_S2 * period_s))


def _clip(x: float, lo: float = -1.0, hi: float = 1.0) -> float:
    return lo if x < lo else hi if x > hi else x
