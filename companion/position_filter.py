"""A constant-velocity Kalman filter on GPS position and velocity (filterpy).

A fix carries metre-level error; much of it is white from fix to fix, and chasing it
makes a boat keeping station spin on the spot. The filter keeps the slowly wandering
part (no filter can remove that without another reference) and smooths the rest.
State x = [n, e, v_n, v_e] in a local frame about the first fix; the GPS measures
all four.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from companion.boards import GpsFix
from companion.geo import LocalFrame

POSITION_SIGMA_M = 0.5
VELOCITY_SIGMA_M_S = 0.1
ACCEL_SIGMA_M_S2 = 0.3  # how hard a 1 m boat can manoeuvre: the process noise


class PositionFilter:
    def __init__(self) -> None:
        self.frame: LocalFrame | None = None
        self.kf = KalmanFilter(dim_x=4, dim_z=4)
        self.kf.H = np.eye(4)
        self.kf.R = np.diag([POSITION_SIGMA_M**2] * 2 + [VELOCITY_SIGMA_M_S**2] * 2)
        self._last_s: float | None = None

    def update(self, fix: GpsFix) -> None:
        if fix.fix_type < 2:
            return
        if self.frame is None:
            self.frame = LocalFrame(fix.lat_deg, fix.lon_deg)
        n, e = self.frame.to_ne_m(fix.lat_deg, fix.lon_deg)
        vn = fix.speed_m_s * np.cos(fix.course_rad)
        ve = fix.speed_m_s * np.sin(fix.course_rad)
        z = np.array([n, e, vn, ve])
        kf = self.kf
        if self._last_s is None:
            kf.x = z.copy()
            kf.P = np.diag([POSITION_SIGMA_M**2] * 2 + [VELOCITY_SIGMA_M_S**2] * 2)
        else:
            dt = max(1e-3, fix.time_s - self._last_s)
            # x' = F x: position integrates velocity over dt
            kf.F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]],
                            dtype=float)
            # Q for white acceleration noise (discrete Wiener process acceleration model)
            q = ACCEL_SIGMA_M_S2**2
            g = np.array([[dt**2 / 2, 0], [0, dt**2 / 2], [dt, 0], [0, dt]])
            kf.Q = g @ g.T * q
            kf.predict()
            kf.update(z)
        self._last_s = fix.time_s

    @property
    def ready(self) -> bool:
        return self._last_s is not None

    @property
    def time_s(self) -> float:
        """When the fix the estimate stands at was measured."""
        if self._last_s is None:
            raise RuntimeError("no fix yet")
        return self._last_s

    def north_east_m(self) -> tuple[float, float]:
        """Position in the local frame about the first fix, at `time_s`."""
        return float(self.kf.x[0]), float(self.kf.x[1])

    def lat_lon(self) -> tuple[float, float]:
        if self.frame is None:
            raise RuntimeError("no fix yet")
        return self.frame.to_lat_lon(float(self.kf.x[0]), float(self.kf.x[1]))

    def velocity_ne_m_s(self) -> tuple[float, float]:
        return float(self.kf.x[2]), float(self.kf.x[3])
