"""The hull's maneuvering model as the companion knows it: the boat's data sheet.

What the thrusters make the hull do in still water, so the disturbance estimator
(`companion.disturbance`) can take it away from what the accelerometer measured.
Fossen's 3-DOF model (2011, eq. 6.2) with the centre of gravity at the origin:

    M ν̇ + C(ν) ν + D(ν) ν = τ,     τ = [T_l + T_r, 0, b (T_l − T_r)],  T = T_max c|c|

Where the numbers come from: the data sheet of the boat (the table in
`sim.hydrodynamics`: masses and added masses after Fossen's Otter recipe, damping
chosen for the ≈1 m/s hull, the thrusters' bollard pull ahead and astern). On a real
boat they would be identified from a few runs (a top-speed run gives X_u and X_u|u|; a
coast-down the surge time constant; a turning circle the yaw damping). The companion
never imports the simulator, so the figures are written out here once more; a test
checks they describe the simulated hull.

When the model is wrong, what it mispredicts is read as disturbance: a drag
coefficient off by δ shows up as D = −δ u|u| / m₁₁ along the bow (0.9 m/s² · δ/14 at
top speed), steady at a steady speed, and the compensator then leans against it as it
would against a head current. The outer loops' integrals (the speed PI, ILOS) take up
what stays steady, so a wrong model costs a bias of the feed-forward, not stability.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HullModel:
    mass_kg: float = 15.0
    added_mass_surge_kg: float = 1.5
    added_mass_sway_kg: float = 22.5
    inertia_kg_m2: float = 1.5
    added_inertia_yaw_kg_m2: float = 2.55
    surge_lin: float = 6.0
    """X_u, N s/m."""
    surge_quad: float = 14.0
    """X_u|u|, N s²/m²."""
    sway_lin: float = 25.0
    sway_quad: float = 50.0
    yaw_lin: float = 3.0
    yaw_quad: float = 3.0
    sway_lift: float = 50.0
    """Y_|u|v, kg/m: the twin hulls' lateral lift per m/s of surge."""
    lift_centre_m: float = -0.25
    thruster_offset_m: float = 0.2
    max_thrust_ahead_n: float = 12.0
    max_thrust_astern_n: float = 8.4

    def thrust_n(self, demand: float) -> float:
        """One thruster's force for a demand in -1..1 (quadratic, saturating)."""
        c = max(-1.0, min(1.0, demand))
        return (self.max_thrust_ahead_n if c >= 0 else self.max_thrust_astern_n) * c * abs(c)

    def nu_dot(self, u: float, v: float, r: float, left: float,
               right: float) -> tuple[float, float, float]:
        """ν̇ = M⁻¹ (τ − C(ν)ν − D(ν)ν) in still water for thruster demands `left`, `right`.

        (u, v, r) in m/s, m/s, rad/s, body frame (x ahead, y starboard, r clockwise).
        """
        t_l, t_r = self.thrust_n(left), self.thrust_n(right)
        m, a11, a22 = self.mass_kg, self.added_mass_surge_kg, self.added_mass_sway_kg
        # C(ν)ν, C_RB + C_A for x_g = 0 (Fossen 2011, eqs. 6.43, 6.44)
        c_x = -(m + a22) * v * r
        c_y = (m + a11) * u * r
        c_n = (a22 - a11) * u * v
        # D(ν)ν: linear, quadratic and the hulls' lift at x_p
        y_lift = self.sway_lift * abs(u) * (v + self.lift_centre_m * r)
        d_x = self.surge_lin * u + self.surge_quad * u * abs(u)
        d_y = self.sway_lin * v + self.sway_quad * v * abs(v) + y_lift
        d_n = self.yaw_lin * r + self.yaw_quad * r * abs(r) + self.lift_centre_m * y_lift
        return ((t_l + t_r - c_x - d_x) / (m + a11),
                (-c_y - d_y) / (m + a22),
                ((t_l - t_r) * self.thruster_offset_m - c_n - d_n)
                / (self.inertia_kg_m2 + self.added_inertia_yaw_kg_m2))

    def accel_m_s2(self, u: float, v: float, r: float, left: float,
                   right: float) -> tuple[float, float]:
        """a_F: the acceleration over ground the thrusters give, what an accelerometer
        sees of it (gravity aside): ν̇ + ω × ν = (u̇ − r v, v̇ + r u)."""
        du, dv, _ = self.nu_dot(u, v, r, left, right)
        return du - r * v, dv + r * u


DATA_SHEET = HullModel()
