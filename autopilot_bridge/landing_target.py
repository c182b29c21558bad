"""LANDING_TARGET: the vision pipeline's target as a GCS (or ArduPilot's AC_PrecLand) reads it.

Angles are the target's offset from the image centre through the pinhole model
(atan((u − c_x) / f_x), atan((v − c_y) / f_y), radians, x right and y down as the
message's MAV_FRAME_BODY_FRD camera convention), size is the box's angular extent, and
time_usec the capture time of the frame it came from (vehicle time): a reader counts the
target's age from it. Nothing is sent while the target is not found.
"""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from companion.vision.bearing import focal_px
from companion.vision.pipeline import VisionPipeline


def landing_target_message(vision: VisionPipeline | None) -> object | None:
    if vision is None:
        return None
    report = vision.report
    if not report.found or report.centroid_px is None or report.box_px is None:
        return None
    cam = vision.camera
    f = focal_px(cam)
    u, v = report.centroid_px
    x0, y0, x1, y1 = report.box_px
    angle_x = math.atan((u - cam.width_px / 2) / f)
    angle_y = math.atan((v - cam.height_px / 2) / f)
    size_x = math.atan((x1 - cam.width_px / 2) / f) - math.atan((x0 - cam.width_px / 2) / f)
    size_y = math.atan((y1 - cam.height_px / 2) / f) - math.atan((y0 - cam.height_px / 2) / f)
    distance_m = report.range_m if report.range_m is not None else 0.0
    return M.MAVLink_landing_target_message(
        max(0, round(report.capture_s * 1e6)), 0, M.MAV_FRAME_BODY_FRD, angle_x, angle_y,
        distance_m, size_x, size_y, type=M.LANDING_TARGET_TYPE_VISION_OTHER)
