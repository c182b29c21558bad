"""Where the target is in the boat's frame, from its pixel and range: the pinhole model.

The camera looks along the bow, `CAM_POS_X` forward of the hull's centre (x right, z
forward, as OpenCV). A pixel column u is seen at bearing β = atan((u − c_x) / f_x)
(clockwise, from the camera), with f_x = (W / 2) / tan(HFOV / 2). The target at range r
from the lens is at (x, y) = (x_cam + r cos β, r sin β) forward and to starboard of the
hull's centre, and its bearing from there is atan2(y, x).
"""

from __future__ import annotations

import math

from companion.camera import CameraConfig


def focal_px(camera: CameraConfig) -> float:
    return (camera.width_px / 2) / math.tan(math.radians(camera.hfov_deg) / 2)


def camera_bearing_rad(u_px: float, camera: CameraConfig) -> float:
    """Clockwise from the camera's axis, in the horizontal plane (level camera)."""
    return math.atan((u_px - camera.width_px / 2) / focal_px(camera))


def position_body_m(bearing_rad: float, range_m: float,
                    camera: CameraConfig) -> tuple[float, float]:
    """(forward, starboard) of the hull's centre, m."""
    return (camera.mount_forward_m + range_m * math.cos(bearing_rad),
            range_m * math.sin(bearing_rad))
