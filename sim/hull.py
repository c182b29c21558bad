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

from sim.environment import wind_forces
from sim.hydrodynamics import HullSpec, acceleration, thrust_n, thruster_forces

HULL_COLLISION_TYPE = 1

# pymunk's Body sends every attribute write through a Python `__setattr__` (a typing
# helper) before the property; these are the properties' own setters, the same write
# without that hop, for the three writes a hull makes every sub-step.
_set_force = pymunk.Body.force.fset
_set_torque = pymunk.Body.torque.fset
_set_velocity = pymunk.Body.velocity.fset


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
        self._still_water = (0.0, 0.0, 0.0)
        """Surge, sway over ground and yaw rate when ν̇_r was last computed."""
        self._relative = (0.0, 0.0)
        """Surge and sway through the water then."""
        self._before_step = (0.0, 0.0, 0.0, 0.0)
        """Velocity east, north and the model's acceleration east, north before a step."""
        self.after_step = (0.0, 0.0, self.body.angle)
        """Velocity east, north and angle as `add_sway_added_mass` left them."""
        self._tau_command: tuple[float, float] | None = None
        self._tau = (0.0, 0.0, 0.0)
        self._thrust_n = (0.0, 0.0)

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
                     external: tuple[float, float, float] = (0.0, 0.0, 0.0),
                     wind_en_m_s: tuple[float, float] | None = None) -> None:
        """Compute ν̇_r and set the force and torque that make pymunk follow it.

        `external` is wave (or other) τ = (X, Y, N) in the body frame; `wind_en_m_s`, the
        air's velocity, adds the wind's τ (`sim.environment.wind_forces`) on the boat's
        velocity through the air. The hull is the only thing that pushes its own body, and
        pymunk clears force and torque after every step, so they are set, not added to.
        The body's state is read once: this runs every sub-step, and each read is a call
        into Chipmunk.
        """
        body = self.body
        vx, vy = body.velocity
        angle = body.angle
        c, s = math.cos(angle), math.sin(angle)
        r = -body.angular_velocity
        # ν_r = Rᵀ (v − V_c): the world-to-body rotation of `to_body`, inlined.
        ex, ny = vx - current_en_m_s[0], vy - current_en_m_s[1]
        u, v = ex * c + ny * s, ex * s - ny * c
        ext_x, ext_y, ext_n = external
        if wind_en_m_s is not None:
            wx, wy = wind_en_m_s
            sp = self.spec
            w = wind_forces((wx * c + wy * s, wx * s - wy * c), (vx * c + vy * s, vx * s - vy * c),
                            sp.length_m, sp.windage_front_m2, sp.windage_side_m2)
            ext_x, ext_y, ext_n = w[0] + ext_x, w[1] + ext_y, w[2] + ext_n
        x, y, n = self._thruster_tau()
        du, dv, dr = acceleration(self.spec, u, v, r, (x + ext_x, y + ext_y, n + ext_n))
        self.nu_dot = (du, dv, dr)
        self._still_water = (vx * c + vy * s, vx * s - vy * c, r)
        self._relative = (u, v)
        # d/dt (R ν_r + V_c) = R (ν̇_r + ω × ν_r) for a steady current; ω × ν = (−r v, r u).
        fwd, stbd = du - r * v, dv + r * u
        ax, ay = fwd * c + stbd * s, fwd * s - stbd * c  # `to_world`, inlined
        m = self.m_surge_kg  # the body's mass: pymunk divides by it again
        _set_force(body, (m * ax, m * ay))  # at the centre of gravity: no moment
        _set_torque(body, -self.m_yaw_kg_m2 * dr)  # pymunk's torque is counter-clockwise
        self._before_step = (vx, vy, ax, ay)

    @property
    def disturbance_m_s2(self) -> tuple[float, float]:
        """Ground truth of what the environment did to the hull, body frame (fwd, stbd).

        The hull's acceleration over ground as it was last applied (current, wind and
        waves included), a = ν̇_r + ω × ν_r, minus what the thrusters alone would give
        at the same velocity over ground ν in still air and still water,
        M⁻¹(τ_thrust − C(ν)ν − D(ν)ν) + ω × ν. It is what a disturbance estimator should
        find, and it is worked out only when asked for (the physics never needs it).
        """
        u_g, v_g, r = self._still_water
        u_r, v_r = self._relative
        du0, dv0, _ = acceleration(self.spec, u_g, v_g, r, self._thruster_tau())
        return (self.nu_dot[0] - du0 - r * (v_r - v_g),
                self.nu_dot[1] - dv0 + r * (u_r - u_g))

    def _thruster_tau(self) -> tuple[float, float, float]:
        """τ of the thrusters for the present command, worked out once per command."""
        if self.command != self._tau_command:
            self._tau_command = self.command
            self._tau = thruster_forces(*self.command, self.spec)
            self._thrust_n = (thrust_n(self.command[0], self.spec),
                              thrust_n(self.command[1], self.spec))
        return self._tau

    @property
    def thrust_n(self) -> tuple[float, float]:
        """Each thruster's force (N) for the present command, left and right."""
        self._thruster_tau()
        return self._thrust_n

    def add_sway_added_mass(self, dt_s: float) -> None:
        """After a pymunk step of `dt_s`: make the solver's impulses act on m₂₂ in sway.

        Whatever changed the velocity beyond the model's own ν̇ was an impulse J from a
        contact or constraint, applied by pymunk as J / m₁₁; its sway part should have
        been J_y / m₂₂. pymunk moves positions at the start of its step, with the
        velocity left by the one before, and then solves at the new angle: so the sway
        axis is the body's as it stands now, and correcting the velocity is enough.
        """
        vx0, vy0, ax, ay = self._before_step
        body = self.body
        vx, vy = body.velocity
        jx, jy = vx - vx0 - ax * dt_s, vy - vy0 - ay * dt_s  # J / m₁₁, world frame
        angle = body.angle
        c, s = math.cos(angle), math.sin(angle)
        sway_m_s = jx * s - jy * c
        k = (1.0 - self.m_surge_kg / self.m_sway_kg) * sway_m_s
        vx, vy = vx - k * s, vy + k * c  # −k along starboard, which is (s, −c)
        _set_velocity(body, (vx, vy))
        self.after_step = (vx, vy, angle)

    @property
    def velocity_before_step(self) -> tuple[float, float]:
        """The body's velocity (east, north) when `apply_forces` last ran."""
        return self._before_step[0], self._before_step[1]
