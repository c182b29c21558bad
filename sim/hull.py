"""One boat's rigid body in the pymunk space, driven by the maneuvering model.

Frames: pymunk's world is x east, y north, angles counter-clockwise from east. The
body frame is x forward, y starboard; heading ψ is clockwise from north
(ψ = π/2 − θ) and the yaw rate r = −ω. The model (`sim.hydrodynamics`) works on the
velocity relative to the water, so with thrusters off a boat drifts with the current.

Added mass in what pymunk resolves (contacts, moorings, booms). The hull's inertia is
M = M_RB + M_A = diag(m + X_u̇, m + Y_v̇, I_z + N_ṙ), but a pymunk body has one mass for
every direction. So the body carries the surge total m₁₁ = m + X_u̇ and the yaw total
I_z + N_ṙ; the model's ν̇ is applied as a force with those same masses, so the model's
forces and the solver's impulses act on one inertia. After each pymunk step the sway part
of the impulse the solver applied (contact, joint or spring) is scaled by m₁₁ / m₂₂, so an
impulse J changes ν by exactly M⁻¹J and momentum with added mass is conserved. A hard
contact along the sway axis is then under-resolved in one sub-step; it is still closing
in the next, so the impulses add up geometrically (by 1 − m₁₁/m₂₂ ≈ 0.56 per sub-step) to
the right total within a few sub-steps. The alternatives fail: a body with the sway total
would over-resolve surge contacts 2.3-fold, and scaling that back overshoots every
sub-step, which does not converge; a body with only the rigid mass lets every constraint
see 15 kg where the water adds more, and lets the model's drag reach a mooring scaled by
m / (m + Y_v̇) (4.8 N of a 12 N drag).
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
        self.m_surge_kg = spec.mass_kg + spec.added_mass_surge_kg
        self.m_sway_kg = spec.mass_kg + spec.added_mass_sway_kg
        self.m_yaw_kg_m2 = spec.inertia_kg_m2 + spec.added_inertia_yaw_kg_m2
        self.body = pymunk.Body(self.m_surge_kg, self.m_yaw_kg_m2)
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
        self._before_step = (0.0, 0.0, 0.0, 0.0)
        """Velocity east, north and the model's acceleration east, north before a step."""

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
        m = self.m_surge_kg  # the body's mass: pymunk divides by it again
        self.body.apply_force_at_world_point((m * ax, m * ay), self.body.position)
        self.body.torque -= self.m_yaw_kg_m2 * dr  # pymunk's torque is counter-clockwise
        vel = self.body.velocity
        self._before_step = (vel.x, vel.y, ax, ay)

    def add_sway_added_mass(self, dt_s: float) -> None:
        """After a pymunk step of `dt_s`: make the solver's impulses act on m₂₂ in sway.

        Whatever changed the velocity beyond the model's own ν̇ was an impulse J from a
        contact or constraint, applied by pymunk as J / m₁₁; its sway part should have
        been J_y / m₂₂. pymunk moves positions at the start of its step, with the
        velocity left by the one before, and then solves at the new angle: so the sway
        axis is the body's as it stands now, and correcting the velocity is enough.
        """
        vx0, vy0, ax, ay = self._before_step
        vel = self.body.velocity
        jx, jy = vel.x - vx0 - ax * dt_s, vel.y - vy0 - ay * dt_s  # J / m₁₁, world frame
        c, s = math.cos(self.body.angle), math.sin(self.body.angle)
        sway_m_s = jx * s - jy * c
        k = (1.0 - self.m_surge_kg / self.m_sway_kg) * sway_m_s
        dvx, dvy = -k * s, k * c  # −k along starboard, which is (s, −c)
        self.body.velocity = (vel.x + dvx, vel.y + dvy)  # positions move at the next step
