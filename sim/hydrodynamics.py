"""Fossen-style 3-DOF (surge, sway, yaw) maneuvering model of a ~1 m two-thruster boat.

    (M_RB + M_A) ν̇_r + (C_RB(ν_r) + C_A(ν_r)) ν_r + D(ν_r) ν_r = τ            (Fossen 2011, 6.2)

with ν_r = [u_r, v_r, r] the velocity relative to the water (an irrotational current
enters only through ν_r), the centre of gravity at the origin (x_g = 0, so M is
diagonal), and D(ν_r) linear plus quadratic plus the hull's lift. The accelerations are
computed here; `sim.hull` applies them to the pymunk body, which integrates and resolves
contacts and constraints, with the added mass in both (see there for how).

Data sheet. Masses and added masses are the Otter USV's (Fossen's MSS `otter.m` and
Python Vehicle Simulator `otter.py`) recipe applied to a 1 m hull of the paper's
prototype class; damping is chosen, as marked, for the paper's ≈1 m/s boats:

| symbol | value | units | meaning / source |
|---|---|---|---|
| L × B | 1.0 × 0.5 | m | length × beam, the paper's prototype class |
| m | 15.0 | kg | mass (hull, battery, electronics) |
| I_z | 1.5 | kg m² | yaw inertia, ≈ m (L² + B²) / 12 |
| X_u̇ | 1.5 | kg | surge added mass, 0.1 m (Otter) |
| Y_v̇ | 22.5 | kg | sway added mass, 1.5 m (Otter) |
| N_ṙ | 2.55 | kg m² | yaw added inertia, 1.7 I_z (Otter) |
| X_u, X_u|u| | 6.0, 14.0 | N s/m, N s²/m² | surge damping, chosen for the top speed |
| Y_v, Y_v|v| | 25.0, 50.0 | N s/m, N s²/m² | sway damping, chosen (time constant 1.5 s) |
| N_r, N_r|r| | 3.0, 3.0 | N m s, N m s² | yaw damping, chosen (time constant 1.35 s); the |
| | | | Otter's recipe, (I_z + N_ṙ)/1 s and 10× that, would give 4.05 and 40.5, |
| | | | which alone does not make straight running stable (the lift below does) |
| Y_|u|v | 50.0 | kg/m | hull lift, |u| times the cross-flow v + x_p r: slender-body |
| | | | lift ½ρπT² per hull (the leading term of Clarke et al. 1983's Y_v′) for |
| | | | two hulls of draft T = 0.126 m; the Otter has no such term |
| x_p | −0.25 | m | where the lift acts, chosen: aft of the centre of gravity, short of |
| | | | slender-body theory's trailing edge (−L/2, which would stiffen the turn |
| | | | to a 7.8 m circle) |
| b | ±0.2 | m | thruster offset from the centre line |
| T_max | 12.0 ahead, 8.4 astern | N | per thruster, T = T_max c|c|, |c| ≤ 1 |

What the model gives, measured in the simulator (`tests/sim/test_hydrodynamics.py`):

| quantity | value | how |
|---|---|---|
| top speed | 1.11 m/s | both thrusters full: 2 T_max = X_u u + X_u|u| u², reached in 40 s |
| turning circle | 3.7 m | diameter, port thruster full and starboard off: the steady turn |
| | | u = 0.73 m/s, v = −0.018 m/s, r = 0.39 rad/s |
| sway–yaw eigenvalues | −1.28, −2.47 /s | straight running at top speed; both negative at every |
| | | speed ahead, slowest −0.67 /s at rest |

Directional stability. Linearised about straight running at surge speed u, sway and
yaw obey M ν̇ = −N(u) ν with det N = Y_v N_r + u (…) + u² [Y_|u|v |x_p| m₂₂ − m₁₁ (Y_v̇ − X_u̇)],
every other term positive, so straight running is stable at every speed ahead exactly
when the lift's arm beats the Munk moment: Y_|u|v |x_p| > m₁₁ (Y_v̇ − X_u̇) / m₂₂ = 9.2 kg.
Here it is 12.5 kg. Without the lift (Y_|u|v = 0) straight running turned unstable above
0.47 m/s, with an eigenvalue of +0.97 /s at top speed, and one thruster full made a 1.3 m
circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HullSpec:
    length_m: float = 1.0
    beam_m: float = 0.5
    freeboard_m: float = 0.35
    """Height of the orange hull above the waterline (what a camera sees)."""
    mass_kg: float = 15.0
    inertia_kg_m2: float = 1.5
    added_mass_surge_kg: float = 1.5
    added_mass_sway_kg: float = 22.5
    added_inertia_yaw_kg_m2: float = 2.55
    thruster_offset_m: float = 0.2
    max_thrust_ahead_n: float = 12.0
    max_thrust_astern_n: float = 8.4
    surge_lin: float = 6.0
    surge_quad: float = 14.0
    sway_lin: float = 25.0
    sway_quad: float = 50.0
    yaw_lin: float = 3.0
    yaw_quad: float = 3.0
    sway_lift: float = 50.0
    """Y_|u|v (kg/m): lateral lift of the twin hulls, skegs and pods, per m/s of surge."""
    lift_centre_m: float = -0.25
    """x_p: where that lift acts, ahead of the centre of gravity (negative: aft)."""
    windage_front_m2: float = 0.15
    windage_side_m2: float = 0.3

    @property
    def top_speed_m_s(self) -> float:
        t = 2 * self.max_thrust_ahead_n
        a, b = self.surge_quad, self.surge_lin
        return (-b + math.sqrt(b * b + 4 * a * t)) / (2 * a)


def thrust_n(command: float, spec: HullSpec) -> float:
    """Thruster force for a demand in -1..1: quadratic in the demand, saturating."""
    c = max(-1.0, min(1.0, command))
    t_max = spec.max_thrust_ahead_n if c >= 0 else spec.max_thrust_astern_n
    return t_max * c * abs(c)


def thruster_forces(left: float, right: float, spec: HullSpec) -> tuple[float, float, float]:
    """τ = [X, Y, N] from the two thruster demands (N positive turns to starboard)."""
    t_l, t_r = thrust_n(left, spec), thrust_n(right, spec)
    return t_l + t_r, 0.0, (t_l - t_r) * spec.thruster_offset_m


def acceleration(spec: HullSpec, u: float, v: float, r: float,
                 tau: tuple[float, float, float]) -> tuple[float, float, float]:
    """ν̇_r from ν_r = (u, v, r) and the applied τ = (X, Y, N), body frame (x fwd, y stbd)."""
    m, a11, a22 = spec.mass_kg, spec.added_mass_surge_kg, spec.added_mass_sway_kg
    # C(ν)ν = C_RB(ν)ν + C_A(ν)ν for x_g = 0 (Fossen 2011, 6.43 and 6.44)
    c_x = -(m + a22) * v * r
    c_y = (m + a11) * u * r
    c_n = (a22 - a11) * u * v  # the Munk moment
    # D(ν)ν: linear plus quadratic, and the lift Y_L = Y_|u|v |u| (v + x_p r) at x_p,
    # where the cross-flow is v + x_p r; it couples sway and yaw (Y_r, N_v, N_r ∝ |u|).
    x_p = spec.lift_centre_m
    y_lift = spec.sway_lift * abs(u) * (v + x_p * r)
    d_x = spec.surge_lin * u + spec.surge_quad * u * abs(u)
    d_y = spec.sway_lin * v + spec.sway_quad * v * abs(v) + y_lift
    d_n = spec.yaw_lin * r + spec.yaw_quad * r * abs(r) + x_p * y_lift
    # ν̇ = M⁻¹ (τ − C(ν)ν − D(ν)ν), M diagonal
    return ((tau[0] - c_x - d_x) / (m + a11),
            (tau[1] - c_y - d_y) / (m + a22),
            (tau[2] - c_n - d_n) / (spec.inertia_kg_m2 + spec.added_inertia_yaw_kg_m2))
