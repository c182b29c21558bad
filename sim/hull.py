"""A ~1 m two-thruster boat hull: rigid body, thrusters and water drag.

Data sheet (core model; the Fossen-style maneuvering model is a later issue):

| quantity | value | notes |
|---|---|---|
| length × beam | 1.0 m × 0.5 m | the paper's prototype class |
| mass m | 15 kg | hull, battery, electronics |
| yaw inertia I_z | 1.5 kg m² | ≈ m (L² + B²) / 12 |
| thruster offset b | ±0.2 m | port/starboard of the centre line |
| max thrust T_max | 12 N ahead, 8.4 N astern | per thruster: T = T_max·c·|c|, |c| ≤ 1 |
| surge drag | 6 u + 14 u|u| N | top speed ≈ 1.2 m/s on both thrusters |
| sway drag | 25 v + 50 v|v| N | a hull resists sideways motion |
| yaw drag | 1.5 r + 1.0 r|r| N m | |

Frames: pymunk's world is x east, y north, angles counter-clockwise from east. The
body frame is x forward, y starboard; heading ψ is clockwise from north (ψ = π/2 − θ).
Drag acts on the velocity relative to the water, so a boat with thrusters off
drifts with the current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk


@dataclass(frozen=True)
class HullSpec:
    length_m: float = 1.0
    beam_m: float = 0.5
    mass_kg: float = 15.0
    inertia_kg_m2: float = 1.5
    thruster_offset_m: float = 0.2
    max_thrust_ahead_n: float = 12.0
    max_thrust_astern_n: float = 8.4
    surge_lin: float = 6.0
    surge_quad: float = 14.0
    sway_lin: float = 25.0
    sway_quad: float = 50.0
    yaw_lin: float = 1.5
    yaw_quad: float = 1.0


def thrust_n(command: float, spec: HullSpec) -> float:
    """Thruster force for a demand in -1..1: quadratic in the demand, saturating."""
    c = max(-1.0, min(1.0, command))
    t_max = spec.max_thrust_ahead_n if c >= 0 else spec.max_thrust_astern_n
    return t_max * c * abs(c)


class Hull:
    """One boat's body in the pymunk space, with the forces applied before each step."""

    def __init__(self, space: pymunk.Space, spec: HullSpec, east_m: float, north_m: float,
                 heading_rad: float) -> None:
        self.spec = spec
        self.body = pymunk.Body(spec.mass_kg, spec.inertia_kg_m2)
        self.body.position = (east_m, north_m)
        self.body.angle = math.pi / 2 - heading_rad
        half_l, half_b = spec.length_m / 2, spec.beam_m / 2
        self.shape = pymunk.Poly(self.body, [(-half_l, -half_b), (half_l * 0.6, -half_b),
                                             (half_l, 0.0), (half_l * 0.6, half_b),
                                             (-half_l, half_b)])
        self.shape.friction = 0.5
        self.shape.elasticity = 0.1
        space.add(self.body, self.shape)
        self.command = (0.0, 0.0)

    @property
    def heading_rad(self) -> float:
        return (math.pi / 2 - self.body.angle) % (2 * math.pi)

    @property
    def yaw_rate_rad_s(self) -> float:
        return -self.body.angular_velocity

    def body_velocity(self, current_en_m_s: tuple[float, float]) -> tuple[float, float]:
        """Surge and sway speed (m/s) through the water."""
        vx = self.body.velocity.x - current_en_m_s[0]
        vy = self.body.velocity.y - current_en_m_s[1]
        c, s = math.cos(self.body.angle), math.sin(self.body.angle)
        return vx * c + vy * s, vx * s - vy * c

    def apply_forces(self, current_en_m_s: tuple[float, float]) -> None:
        sp = self.spec
        u, v = self.body_velocity(current_en_m_s)
        r = self.yaw_rate_rad_s
        t_left, t_right = (thrust_n(c, sp) for c in self.command)
        surge_n = t_left + t_right - (sp.surge_lin * u + sp.surge_quad * u * abs(u))
        sway_n = -(sp.sway_lin * v + sp.sway_quad * v * abs(v))
        yaw_nm = (t_left - t_right) * sp.thruster_offset_m - (sp.yaw_lin * r
                                                               + sp.yaw_quad * r * abs(r))
        # Body (forward, starboard) to the world's (east, north); starboard = forward − 90°.
        c, s = math.cos(self.body.angle), math.sin(self.body.angle)
        fx = surge_n * c + sway_n * s
        fy = surge_n * s - sway_n * c
        self.body.apply_force_at_world_point((fx, fy), self.body.position)
        self.body.torque -= yaw_nm  # pymunk's torque is counter-clockwise
