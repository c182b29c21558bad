"""Image-based visual servoing of one point feature (the paper's Eq. 5-7), for a two-thruster boat.

Normalised image coordinates of the target's centroid (OpenCV camera frame: x right,
y down, z forward), from the pixel (u, v) and the focal length f of `CameraConfig`:

    x = (u − c_x) / f,   y = (v − c_y) / f,   c = (W/2, H/2)

Eq. 5 and 6: the feature moves as ẋ = L_x v_c, v_c = (v_x, v_y, v_z, ω_x, ω_y, ω_z)
the camera's twist, and

    L_x = [ −1/Z    0    x/Z    x y    −(1 + x²)    y ]
          [   0   −1/Z   y/Z  1 + y²    −x y       −x ]

with Z the point's depth along the optical axis. Z comes from the vision range
estimate r (lens to target): the ray through (x, y) has length √(1 + x² + y²) per unit
of depth, so Z = r / √(1 + x² + y²).

Eq. 7 as the standard IBVS law (Chaumette and Hutchinson 2006): v_c = −λ L_x⁺ e with
e = (x − x_d, y − y_d). The paper prints it with a positive gain K on an acceleration;
for e to decay as ė = −λ e the law is on the velocity and the sign is negative.

The boat moves in only two of the six: surge u (m/s, ahead) and yaw rate r (rad/s,
clockwise from above). With the camera CAM_POS_X = a ahead of the hull's centre and
tilted CAM_TILT = θ below the horizontal, the body axes in the camera frame are
forward = cos θ ẑ − sin θ ŷ and down = sin θ ẑ + cos θ ŷ, so

    v_c = J_b [u, r]ᵀ,   J_b = [ 0        a      ]   (yaw swings the lens sideways: ω × a·forward)
                               [ −sin θ   0      ]
                               [ cos θ    0      ]
                               [ 0        0      ]
                               [ 0        cos θ  ]
                               [ 0        sin θ  ]

The twist is reduced by servoing in the boat's own coordinates, [u, r] = −λ (L J_b)⁺ e
(the task Jacobian of the controllable degrees of freedom), not by projecting the
6-DOF twist afterwards: the pseudo-inverse then picks the best surge and yaw rate,
rather than the best twist the boat cannot fly. A point's centroid alone cannot set
the surge (on the axis, surge does not move it: L J_b's first column is zero there),
so the servoed features are the horizontal centroid x and the depth Z, with the depth
row of a 3-D point, Ż = −v_z − y Z ω_x + x Z ω_y, and Z_d the stand-off at contact.
The vertical coordinate y is fixed by the range and the mount height on a boat that
neither heaves nor pitches on command, so it is not servoed.

The cascade takes a heading and a surge speed (`HeadingSpeed`): the yaw rate becomes a
heading ahead of the present one by r times a horizon, ψ_d = ψ + r T_h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.camera import CameraConfig
from companion.geo import wrap_pi
from companion.setpoints import HeadingSpeed
from companion.vision.bearing import focal_px
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("DOCK_IBVS_GAIN", ParamType.REAL32, 1.0, 0.01, 5.0, "1/s",
             "IBVS gain λ of v = −λ L⁺ e (paper Eq. 7): the rate the image error decays; "
             "also the depth law's u = λ (Z − Z_d) of the PID and SARSA servos."),
    ParamDef("DOCK_STANDOFF", ParamType.REAL32, 0.6, 0.0, 5.0, "m",
             "Depth of the target from the lens at contact (the depth setpoint Z_d)."),
    ParamDef("DOCK_HDG_HOR", ParamType.REAL32, 1.0, 0.05, 10.0, "s",
             "Horizon turning the servo's yaw rate into a heading setpoint: ψ_d = ψ + r T_h."),
    ParamDef("DOCK_SPD_MAX", ParamType.REAL32, 1.0, 0.0, 3.0, "m/s",
             "Largest surge speed the visual servo asks for, ahead or astern."),
)


@dataclass(frozen=True)
class IbvsGains:
    gain_1_s: float
    standoff_m: float
    heading_horizon_s: float
    max_speed_m_s: float

    @staticmethod
    def from_params(p: ParamStore) -> IbvsGains:
        return IbvsGains(p.get("DOCK_IBVS_GAIN"), p.get("DOCK_STANDOFF"), p.get("DOCK_HDG_HOR"),
                         p.get("DOCK_SPD_MAX"))


def normalised(u_px: float, v_px: float, camera: CameraConfig) -> tuple[float, float]:
    """(x, y) of a pixel on the plane at unit depth (pinhole, principal point at the centre)."""
    f = focal_px(camera)
    return (u_px - camera.width_px / 2) / f, (v_px - camera.height_px / 2) / f


def depth_m(range_m: float, x: float, y: float) -> float:
    """Z along the optical axis of a point `range_m` from the lens on the ray through (x, y)."""
    return range_m / math.sqrt(1.0 + x * x + y * y)


def interaction_matrix(x: float, y: float, z_m: float) -> np.ndarray:
    """L_x of Eq. 6 (2×6), for a point at normalised (x, y) and depth Z."""
    if not z_m > 0:
        raise ValueError(f"depth must be positive, got {z_m}")
    return np.array([[-1 / z_m, 0.0, x / z_m, x * y, -(1 + x * x), y],
                     [0.0, -1 / z_m, y / z_m, 1 + y * y, -x * y, -x]])


def depth_row(x: float, y: float, z_m: float) -> np.ndarray:
    """Ż per unit of camera twist for a 3-D point (1×6)."""
    return np.array([[0.0, 0.0, -1.0, -y * z_m, x * z_m, 0.0]])


def camera_twist(L: np.ndarray, error: np.ndarray, gain_1_s: float) -> np.ndarray:
    """Eq. 7 as a velocity law: v_c = −λ L⁺ e (the 6-DOF twist)."""
    return -gain_1_s * np.linalg.pinv(L) @ error


def body_to_camera(camera: CameraConfig) -> np.ndarray:
    """J_b (6×2): the camera's twist from the boat's surge (m/s) and yaw rate (rad/s)."""
    a = camera.mount_forward_m
    th = math.radians(camera.tilt_down_deg)
    return np.array([[0.0, a],
                     [-math.sin(th), 0.0],
                     [math.cos(th), 0.0],
                     [0.0, 0.0],
                     [0.0, math.cos(th)],
                     [0.0, math.sin(th)]])


@dataclass(frozen=True)
class ServoCommand:
    surge_m_s: float
    yaw_rate_rad_s: float


def boat_servo(x: float, y: float, z_m: float, x_d: float, gains: IbvsGains,
               camera: CameraConfig) -> ServoCommand:
    """[u, r] = −λ (L_s J_b)⁺ e for the features s = (x, Z), e = (x − x_d, Z − Z_d)."""
    L_s = np.vstack([interaction_matrix(x, y, z_m)[:1], depth_row(x, y, z_m)])
    error = np.array([x - x_d, z_m - gains.standoff_m])
    u, r = -gains.gain_1_s * np.linalg.pinv(L_s @ body_to_camera(camera)) @ error
    u = max(-gains.max_speed_m_s, min(gains.max_speed_m_s, float(u)))
    return ServoCommand(u, float(r))


def heading_speed_setpoint(cmd: ServoCommand, heading_rad: float,
                           gains: IbvsGains) -> HeadingSpeed:
    """The cascade's setpoint: ψ_d = ψ + r T_h, u_d = u."""
    return HeadingSpeed(wrap_pi(heading_rad + cmd.yaw_rate_rad_s * gains.heading_horizon_s),
                        cmd.surge_m_s)


def servo_from_pixels(u_px: float, v_px: float, range_m: float, heading_rad: float,
                      gains: IbvsGains, camera: CameraConfig) -> HeadingSpeed:
    """A vision report's centroid and range to the cascade's setpoint (target at image centre)."""
    x, y = normalised(u_px, v_px, camera)
    return heading_speed_setpoint(boat_servo(x, y, depth_m(range_m, x, y), 0.0, gains, camera),
                                  heading_rad, gains)
