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

The paper gives no values for g_x and g_y. g_x ≈ 0.4-0.5 rad per m/s² is what the
hull asks for at cruise: a push D to starboard is cancelled by a crab whose sway
through the water makes the sway drag m₂₂ D, v = m₂₂ D / (Y_v + Y_|u|v u) at u = 1 m/s,
δ = v / u ≈ 0.5 D (`companion.hull_model`).

What was measured (river, `corral bench --disturbance` and the
same runs with the simulator's true disturbance put in place of the estimate, "oracle"):

* The bench first measured the leg from the wrong line (see `sim.bench_disturbance`):
  against the leg she was given, off is 0.16 m RMS (RTK GPS, seeds 0-3), not 0.34.
* The estimate is not late: the cross-correlation of estimate and truth peaks at lag 0
  (10 ms steps) on both axes in the river and the chop.
* Even the oracle does not reach 0.6×. Alg. 2 with the true D and no high-pass,
  heading term only (g_y = 0): leg 0.80× (0.129 against 0.162 m), station keeping with
  a perfect position 0.89× (0.66 against 0.74 m, 3 min, seeds 0-2). The hull's own
  crab (the sway drag above, inverted, scheduled on the speed): leg 0.74×. A surge
  force fed forward to the thrusters (−m₁₁ D_x): station keeping 1.13-1.19×, worse.
  The speed term g_y makes every case worse: the speed PI already holds a steady
  push along the bow, and the one lever against a push to the side is the heading,
  whose effect reaches the position only through the sway and the crab.
* With the estimate instead of the truth, and Q_ba at 0.005 as it first was, the
  heading term was worse than off on the leg (1.25×, 0.203 m): the estimate's error to
  starboard (0.14 m/s² RMS against the truth's σ of 0.32) was mostly slow (0.13 after
  a 1 s mean), the filter's velocity error over ground (0.06-0.09 m/s) times the hull's
  damping (≈ 2 /s) and the accelerometer bias's error (0.06-0.11 m/s²); at g_x 0.4 a
  3° heading error for the outer loop to undo. With Q_ba at 0.03 (`companion.disturbance`)
  that error is 0.10 (0.08 after 1 s), and the defaults (high-pass 5 s, g_x 0.4,
  g_y 0) beat off on the leg: 0.88× with RTK GPS (0.157 against 0.179 m, 10 seeds,
  `corral bench --disturbance --runs 10 --keep-seconds 300`), 1.00× with the standard
  GPS. Station keeping does not gain: 1.02× (standard GPS), 1.20× (RTK, 0.92 against
  0.77 m), 1.01× (perfect position). Without the high-pass the leg is worse (1.1×):
  what is left of the estimate's slow error is still the outer loops' to take.
* Floors: in calm water the leg is 0.02 m RMS and station keeping 0.31 m p95 (the
  station-keeping law's own dead band, 0.3 × LOIT_RADIUS), so the compensator could
  in principle take off most of the river's share; with the standard GPS (σ 1.5 m,
  correlated over a minute) station keeping is bounded by the GPS: the navigation's
  own error is 3.4 m p95 against a radius of 4.0 m.
* Earlier (before the bench's line was fixed, so on a figure dominated by the slant):
  g_y = 0.5-1 s without the high-pass and the speed adjustment in the speed loop's
  feed-forward were each worse at station keeping (1.0-2.1 m against 0.67-0.93 m).

* The force-domain law (DIST_LAW = 1, `force_law`): the heading turned by
  atan2(F_s, T_a + Y_δ) for F = −M D, so that at cruise it leans as Alg. 2 does and at
  rest, where Alg. 2's cruise gain is all it has, it leans by the force balance.
  Screened in the river, seeds 0-7, station keeping 300 s with a perfect position
  (p95, off 0.762 m) and the leg with RTK GPS (RMS, off 0.185 m), ratios on/off,
  estimate / oracle: Alg. 2 1.04× / 0.97× and 0.77× / 0.72×; the force law as first
  written (0.5 N floor, F's part along the bow fed forward to the speed loop as a
  thrust) 3.6× / 17× and 0.78× / 0.73×, its bow flipping between ±1 rad at rest;
  20 N floor with the thrust 1.11× / 0.99×; 20 N floor without it (this law)
  0.94× / 0.92× and 0.77× / 0.72×. The thrust at rest is rectified: the brake lets
  no astern thrust through while she is not surely moving ahead, so a push's
  zero-mean swing nets thrust ahead. At the bench's size (same seeds, on/off, this
  law with the estimate): station keeping 10 min, seeds 0-9, perfect position 0.93×
  (0.681 against 0.735 m, 9 seeds of 10 better; Alg. 2 on the same seeds 0.98×),
  RTK 0.90× (0.697 / 0.776 m, 7 of 10; Alg. 2 1.10×), standard GPS 0.99× (4.13 /
  4.17 m); the leg, seeds 0-19, RTK 0.88× (0.136 / 0.154 m, 14 of 20 better, one
  2.5× worse; Alg. 2 the same to ±0.05× seed by seed: at cruise the two are one
  law), standard GPS 1.01×. Better than Alg. 2 at station keeping, but far from
  0.6× and not better on every case, so DIST_LAW stays 0.

So it stays off by default (DIST_ENABLE = 0): it helps on a leg and not at station
keeping, where with RTK it is worse. (With it on, the at-sea, disturbance, docking,
pymavlink-GCS and chain-mission SITL tests all pass.) The ≤ 0.6× the issue aims at is
not reached, not even with the true disturbance. The next step is the estimate's slow
error at station keeping: a velocity over ground better than the GPS's (so the hull
model's term is right), or D taken from the velocity residual at the outer loop's time
scale. The measurement itself runs either way (telemetry, health).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import wrap_pi
from companion.hull_model import DATA_SHEET, HullModel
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
    ParamDef("DIST_GAIN_Y", ParamType.REAL32, 0.0, 0.0, 10.0, "s",
             "g_y: speed offset (m/s) per m/s/s of disturbance along the bow; a push ahead "
             "slows the speed asked for. 0 by default: every value tried was worse."),
    ParamDef("DIST_TC", ParamType.REAL32, 1.0, 0.0, 30.0, "s",
             "Time constant of the low-pass on the disturbance before the compensator "
             "acts on it (0: none)."),
    ParamDef("DIST_LAW", ParamType.INT32, 0, 0, 1, "",
             "Compensator law: the paper's Alg. 2 (heading and speed offsets), or the "
             "force-domain law (the heading turned so the thrust along the bow also "
             "meets the sideways part of the force the disturbance asks for).",
             values=((0, "Alg. 2"), (1, "Force"))),
    ParamDef("DIST_HP_TC", ParamType.REAL32, 5.0, 0.0, 600.0, "s",
             "Time constant of the high-pass on the disturbance: what stays steady longer "
             "is left to the outer loops' integrals (0: none)."),
)

HEADING_OFFSET_MAX_RAD = 1.0  # Alg. 2: g_x D normalised to −1..+1 rad
FORCE_LAW_NOMINAL_G_X = 0.4
"""The g_x the force law's hull figures give at cruise: DIST_GAIN_X / this scales it."""
FORCE_LAW_MIN_N = 20.0
"""The least force along the bow α is worked out against (N), the hull's drag at
1 m/s. At rest nothing else is there (T₀ = Y_δ = 0): with 0.5 N, what it first was,
any sideways push over 0.8 N held the bow at ±1 rad, flipping with the push's sign
(43 % of the ticks at station keeping), and she held station 3.6× worse than off;
with 20 N the lean at rest is F_s / 20 N, 1.9 rad per m/s², 0.94× (module notes)."""


@dataclass(frozen=True)
class CompensatorGains:
    enabled: bool
    g_x: float
    g_y: float
    tc_s: float
    hp_tc_s: float = 0.0
    force_law: bool = False
    """DIST_LAW = 1: `Compensator.adjust` runs the force-domain law, not Alg. 2."""

    @staticmethod
    def from_params(p: ParamStore) -> CompensatorGains:
        return CompensatorGains(bool(p.get("DIST_ENABLE")), p.get("DIST_GAIN_X"),
                                p.get("DIST_GAIN_Y"), p.get("DIST_TC"), p.get("DIST_HP_TC"),
                                p.get("DIST_LAW") == 1)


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
               gains: CompensatorGains, heading_rad: float | None = None) -> HeadingSpeed:
        """θ_d and ẋ_d from the outer loop's θ_t and ṡ and D_m (along the bow, to
        starboard, m/s²) measured at `now_s` with the bow at `heading_rad` (the force
        law needs it; Alg. 2 does not)."""
        d_fwd, d_stbd = self._band_passed(d_m_s2, now_s, gains)
        if gains.force_law:
            if heading_rad is None:
                raise ValueError("the force-domain law needs the bow's heading")
            return force_law(target, (d_fwd, d_stbd), heading_rad, gains)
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


def force_law(target: HeadingSpeed, d_m_s2: tuple[float, float], heading_rad: float,
              gains: CompensatorGains, hull: HullModel = DATA_SHEET) -> HeadingSpeed:
    """The force-domain law (DIST_LAW = 1): a departure from Alg. 2, see the module's notes.

    F = −M D is the force that cancels the disturbance (body frame, M = diag(m₁₁, m₂₂)).
    Seen from the outer loop's heading θ_t it has a part along it, F_a, and one to its
    starboard, F_s. The hull makes force along its bow only, T_a = T₀(ṡ) + F_a, with
    T₀ the still-water drag at the speed asked for; turned by α from θ_t it puts
    T_a sin α across, and at speed u the crab adds the hulls' lift Y_δ(u) α,
    Y_δ = (Y_v + Y_|u|v u) u, so α = atan2(F_s, T_a + Y_δ), the denominator at least
    `FORCE_LAW_MIN_N`, α capped at ±1 rad. At cruise that is Alg. 2's g_x ≈ 0.4 rad per
    m/s²; at rest (ṡ = 0, T₀ = 0) it turns the bow further into a push from the side,
    the one way a two-thruster hull can meet it. F_s and F_a are scaled by g_x / 0.4.
    The speed is the outer loop's: F's part along the bow is left to the speed PI (fed
    forward as a thrust it made station keeping worse, see the module's notes)."""
    scale = gains.g_x / FORCE_LAW_NOMINAL_G_X
    f_fwd = -(hull.mass_kg + hull.added_mass_surge_kg) * d_m_s2[0]   # F = −M D
    f_stbd = -(hull.mass_kg + hull.added_mass_sway_kg) * d_m_s2[1]
    rel = heading_rad - target.heading_rad  # the bow from θ_t, clockwise
    f_a = f_fwd * math.cos(rel) - f_stbd * math.sin(rel)  # F in θ_t's frame
    f_s = f_fwd * math.sin(rel) + f_stbd * math.cos(rel)
    u = abs(target.surge_m_s)
    t_0 = hull.surge_lin * u + hull.surge_quad * u * u
    y_delta = (hull.sway_lin + hull.sway_lift * u) * u
    alpha = math.atan2(scale * f_s, max(FORCE_LAW_MIN_N, t_0 + scale * f_a + y_delta))
    alpha = max(-HEADING_OFFSET_MAX_RAD, min(HEADING_OFFSET_MAX_RAD, alpha))
    return HeadingSpeed((target.heading_rad + alpha) % (2 * math.pi), target.surge_m_s)


def _first_order(state: tuple[float, float] | None, d: tuple[float, float], dt_s: float,
                 tc_s: float) -> tuple[float, float]:
    if state is None or tc_s <= 0.0:
        return d
    k = dt_s / (tc_s + dt_s)
    return state[0] + k * (d[0] - state[0]), state[1] + k * (d[1] - state[1])
