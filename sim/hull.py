"""One boat's rigid body in the pymunk space, driven by the maneuvering model.

Frames: pymunk's world is x east, y north, angles counter-clockwise from east. The
body frame is x forward, y starboard; heading ψ is clockwise from north
(ψ = π/2 − θ) and the yaw rate r = −ω. The model (`sim.hydrodynamics`) works on the
velocity relative to the water, so with thrusters off a boat drifts with the current.
"""

from __future__ import annotations

import math

import pymunk

from sim.hydrodynamics import HullSpec, acceleration, thruster_forces

HULL_COLLISION_TYPE = 1


class Hull:
    def __init__(self, space: pymunk.Space, spec: HullSpec, east_m: float, north_m: float,
                 heading_rad: float, index: int = 0) -> None:
        self.spec = spec
        self.body = pymunk.Body(spec.mass_kg, spec.inertia_kg_m2)
        self.body.position = (east_m, north_m)
        self.body.angle = math.pi / 2 - heading_rad
        half_l, half_b = spec.length_m / 2, spec.beam_m / 2
        self.outline = [(-half_l, -half_b), (half_l * 0.6, -half_b), (half_l, 0.0),
                        (half_l * 0.6, half_b), (-half_l, half_b)]
        self.shape = pymunk.Poly(self.body, self.outline)
        self.shape.friction = 0.5
        self.shape.elasticity = 0.1
        self.shape.collision_type = HULL_COLLISION_TYPE
        self.shape.index = index  # type: ignore[attr-defined]
        space.add(self.body, self.shape)
        self.command = (0.0, 0.0)
        self.nu_dot = (0.0, 0.0, 0.0)
        """Last ν̇_r computed: ground truth for the IMU."""

    @property
    def heading_rad(self) -> float:
        return (math.pi / 2 - self.body.angle) % (2 * math.pi)

    @property
    def yaw_rate_rad_s(self) -> float:
        return -self.body.angular_velocity

    def to_body(self, east: float, north: float) -> tuple[float, float]:
        """A world-frame vector in the body frame (forward, starboard)."""
        c, s = math.cos(self.body.angle), math.sin(self.body.angle)
        return east * c + north * s, east * s - north * c

    def to_world(self, fwd: float, stbd: float) -> tuple[float, float]:
        c, s = math.cos(self.body.angle), math.sin(self.body.angle)
        return fwd * c + stbd * s, fwd * s - stbd * c

    def body_velocity(self, current_en_m_s: tuple[float, float]) -> tuple[float, float]:
        """Surge and sway speed (m/s) through the water."""
        return self.to_body(self.body.velocity.x - current_en_m_s[0],
                            self.body.velocity.y - current_en_m_s[1])

    def apply_forces(self, current_en_m_s: tuple[float, float],
                     external: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Compute ν̇_r and apply the force and torque that make pymunk follow it.

        `external` is wind and wave τ = (X, Y, N) in the body frame.
        """
        u, v = self.body_velocity(current_en_m_s)
        r = self.yaw_rate_rad_s
        x, y, n = thruster_forces(*self.command, self.spec)
        tau = (x + external[0], y + external[1], n + external[2])
        du, dv, dr = acceleration(self.spec, u, v, r, tau)
        self.nu_dot = (du, dv, dr)
        # d/dt (R ν_r + V_c) = R (ν̇_r + ω × ν_r) for a steady current; ω × ν = (−r v, r u).
        ax, ay = self.to_world(du - r * v, dv + r * u)
        m = self.spec.mass_kg
        self.body.apply_force_at_world_point((m * ax, m * ay), self.body.position)
        self.body.torque -= self.spec.inertia_kg_m2 * dr  # pymunk's torque is counter-clockwise
