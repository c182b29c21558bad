"""Alg. 2's inner controller: lean the outer loop's setpoint against the disturbance.

The outer controller (way-point guidance, station keeping, later the visual servo)
sets θ_t whenever its input arrives; on every inner-loop tick

    θ_d = θ_t − g_x D_m(x)                                                (Alg. 2)
    ẋ_d = ṡ − g_y D_m(y)

The paper's IMU axes are its image's: X across the image (to starboard), Y the other
one of the two that "have the primary influence on the heading and speed", so here
D_m(x) is the disturbance to starboard (it turns the bow against it: a push to
starboard steers to port) and D_m(y) the one along the bow (a push ahead slows the
speed asked for). g_x "normalises the output to between −1 and +1 radians": the heading
offset is held inside ±1 rad; the speed stays inside ±SPEED_MAX_M_S.

D_m passes a first-order low-pass over `DIST_TC` first. The thrusters and the hull
cannot follow the waves' second-by-second surge and sway (the inner loop's own wave
filter, `heading_speed.WAVE_FILTER_S`, argues the same); what is left is the gusts,
the current's changes and the waves' drift, which they can.

The paper gives no values for g_x and g_y. What was measured (river, RTK-class GPS so
that the GPS's own error does not hide the loop's; `corral bench --disturbance`):

* g_y = 0.5-1 s without the high-pass: station keeping worse (p95 1.0-2.1 m against
  0.67-0.93 m off, 3 seeds): asking for speed along the bow against the current's
  steady push drives her past the point, since the speed PI makes the speed good;
* with the high-pass (DIST_HP_TC 5 s) g_y = 0.3 is neutral (0.97×), and g_x = 0.4
  is neutral on the leg (1.03×);
* the defaults together, 5 seeds, 5 min: leg 1.17×, station keeping 1.20× (worse).

* the speed adjustment put into the speed loop's feed-forward only (the PI holding
  ṡ), g_y = 1 s: station keeping 1.44× (no high-pass) and 1.54× (5 s), 3 seeds.

Why, most likely: along the bow in the river the estimate's error over 1 s (0.15-0.19
m/s² RMS) is larger than the disturbance's own variation over 1 s (σ 0.10), so leaning
on it adds more than it takes away; to starboard (error 0.11-0.15 against σ 0.29) it
is better, and the heading term is the neutral one.

So it stays off by default (DIST_ENABLE = 0): Alg. 2's feed-through does not beat the
outer loops' integrals here, and the ≤ 0.6× the issue aims at is not reached. The
measurement itself runs either way (telemetry, health).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import wrap_pi
from companion.limits import SPEED_MAX_M_S
from companion.setpoints import HeadingSpeed
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("DIST_ENABLE", ParamType.INT32, 0, 0, 1, "",
             "Disturbance compensator (the paper's Alg. 2) in the inner loop of way-point "
             "guidance and station keeping.", values=((0, "Off"), (1, "On"))),
    ParamDef("DIST_GAIN_X", ParamType.REAL32, 0.4, 0.0, 10.0, "",
             "g_x: heading offset (rad) per m/s/s of disturbance to starboard; sign: steer "
             "against it. Units: rad per m/s/s."),
    ParamDef("DIST_GAIN_Y", ParamType.REAL32, 0.3, 0.0, 10.0, "s",
             "g_y: speed offset (m/s) per m/s/s of disturbance along the bow; a push ahead "
             "slows the speed asked for."),
    ParamDef("DIST_TC", ParamType.REAL32, 1.0, 0.0, 30.0, "s",
             "Time constant of the low-pass on the disturbance before the compensator "
             "acts on it (0: none)."),
    ParamDef("DIST_HP_TC", ParamType.REAL32, 5.0, 0.0, 600.0, "s",
             "Time constant of the high-pass on the disturbance: what stays steady longer "
             "is left to the outer loops' integrals (0: none)."),
)

HEADING_OFFSET_MAX_RAD = 1.0  # Alg. 2: g_x D normalised to −1..+1 rad


@dataclass(frozen=True)
class CompensatorGains:
    enabled: bool
    g_x: float
    g_y: float
    tc_s: float
    hp_tc_s: float = 0.0

    @staticmethod
    def from_params(p: ParamStore) -> CompensatorGains:
        return CompensatorGains(bool(p.get("DIST_ENABLE")), p.get("DIST_GAIN_X"),
                                p.get("DIST_GAIN_Y"), p.get("DIST_TC"), p.get("DIST_HP_TC"))


class Compensator:
    """INNER_CONTROLLER(θ_t, D_m); the low-passed D_m and its time are its state."""

    def __init__(self) -> None:
        self.d_lf_m_s2: tuple[float, float] | None = None
        self.d_slow_m_s2: tuple[float, float] | None = None
        """What the high-pass takes away: D_m low-passed over DIST_HP_TC."""
        self._last_s: float | None = None

    def reset(self) -> None:
        self.d_lf_m_s2 = None
        self.d_slow_m_s2 = None
        self._last_s = None

    def adjust(self, target: HeadingSpeed, d_m_s2: tuple[float, float], now_s: float,
               gains: CompensatorGains) -> HeadingSpeed:
        """θ_d and ẋ_d from the outer loop's θ_t and ṡ and D_m (along the bow, to
        starboard, m/s²) measured at `now_s`."""
        d_fwd, d_stbd = self._band_passed(d_m_s2, now_s, gains)
        offset = max(-HEADING_OFFSET_MAX_RAD, min(HEADING_OFFSET_MAX_RAD, gains.g_x * d_stbd))
        theta_d = wrap_pi(target.heading_rad - offset) % (2 * math.pi)   # Alg. 2
        x_d = target.surge_m_s - gains.g_y * d_fwd                      # Alg. 2
        return HeadingSpeed(theta_d, max(-SPEED_MAX_M_S, min(SPEED_MAX_M_S, x_d)))

    def _band_passed(self, d: tuple[float, float], now_s: float,
                     gains: CompensatorGains) -> tuple[float, float]:
        """D_m low-passed over DIST_TC, less its low-pass over DIST_HP_TC (each first
        order, backward Euler: d_f += Δt / (τ + Δt) (d − d_f)); the slow part starts
        at zero, so a push already there when the compensator starts is leant on at
        once and handed over to the outer loops' integrals over DIST_HP_TC."""
        dt = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        self.d_lf_m_s2 = _first_order(self.d_lf_m_s2, d, dt, gains.tc_s)
        if gains.hp_tc_s <= 0.0:
            return self.d_lf_m_s2
        self.d_slow_m_s2 = _first_order(self.d_slow_m_s2 or (0.0, 0.0), self.d_lf_m_s2, dt,
                                        gains.hp_tc_s)
        return (self.d_lf_m_s2[0] - self.d_slow_m_s2[0],
                self.d_lf_m_s2[1] - self.d_slow_m_s2[1])


def _first_order(state: tuple[float, float] | None, d: tuple[float, float], dt_s: float,
                 tc_s: float) -> tuple[float, float]:
    if state is None or tc_s <= 0.0:
        return d
    k = dt_s / (tc_s + dt_s)
    return state[0] + k * (d[0] - state[0]), state[1] + k * (d[1] - state[1])
