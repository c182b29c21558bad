"""The PID visual-servo baseline the paper compares SARSA(λ) with (its Fig. 13).

Steering is a PID on the centroid's normalised horizontal error x = (u − c_x)/f (the
tangent of the bearing from the lens), giving a yaw rate, positive to starboard:

    r = K_p x + K_i ∫x dt + K_d ẋ,   the integral clamped to |K_i ∫x dt| ≤ r_I

with dt the time between the vision reports used (the measurement's own clock,
never a nominal period), and ẋ their finite difference. The surge is the same as
the IBVS law's on the optical axis, u = λ (Z − Z_d) clipped to DOCK_SPD_MAX, so the
two controllers differ only in how they steer. The yaw rate becomes a heading
setpoint as in `ibvs.heading_speed_setpoint`.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.docking.ibvs import IbvsGains, ServoCommand
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("DOCK_PID_P", ParamType.REAL32, 1.5, 0.0, 20.0, "rad/s",
             "PID visual servo: yaw rate per unit of normalised centroid error (tan bearing)."),
    ParamDef("DOCK_PID_I", ParamType.REAL32, 0.2, 0.0, 20.0, "rad/s",
             "PID visual servo: yaw rate per unit of centroid error integrated over 1 s."),
    ParamDef("DOCK_PID_D", ParamType.REAL32, 0.1, 0.0, 20.0, "rad",
             "PID visual servo: yaw rate per unit per second of centroid error rate."),
    ParamDef("DOCK_PID_IMAX", ParamType.REAL32, 0.3, 0.0, 5.0, "rad/s",
             "PID visual servo: largest yaw rate the integral term may hold."),
)


@dataclass(frozen=True)
class PidGains:
    kp: float
    ki: float
    kd: float
    i_max_rad_s: float

    @staticmethod
    def from_params(p: ParamStore) -> PidGains:
        return PidGains(p.get("DOCK_PID_P"), p.get("DOCK_PID_I"), p.get("DOCK_PID_D"),
                        p.get("DOCK_PID_IMAX"))


class PidServo:
    def __init__(self, gains: PidGains, ibvs: IbvsGains) -> None:
        self.gains = gains
        self.ibvs = ibvs
        self.reset()

    def reset(self) -> None:
        self._i_rad_s = 0.0
        self._last: tuple[float, float] | None = None  # (time, x) of the previous report

    def update(self, x: float, z_m: float, capture_s: float) -> ServoCommand:
        """The command for a report of normalised error `x` at depth `z_m`, captured then."""
        g = self.gains
        d_term = 0.0
        if self._last is not None and capture_s > self._last[0]:
            dt_s = capture_s - self._last[0]
            self._i_rad_s += g.ki * x * dt_s
            self._i_rad_s = max(-g.i_max_rad_s, min(g.i_max_rad_s, self._i_rad_s))
            d_term = g.kd * (x - self._last[1]) / dt_s
        if self._last is None or capture_s > self._last[0]:
            self._last = (capture_s, x)
        r = g.kp * x + self._i_rad_s + d_term
        u = self.ibvs.gain_1_s * (z_m - self.ibvs.standoff_m)
        u = max(-self.ibvs.max_speed_m_s, min(self.ibvs.max_speed_m_s, u))
        return ServoCommand(u, r)
