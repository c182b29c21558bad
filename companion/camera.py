"""The forward camera the boat carries: its parameters, read by vision and by the simulator."""

from __future__ import annotations

from dataclasses import dataclass

from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("CAM_WIDTH", ParamType.INT32, 640, 160, 1920, "", "Camera image width (pixels).",
             reboot_required=True),
    ParamDef("CAM_HEIGHT", ParamType.INT32, 480, 120, 1080, "", "Camera image height (pixels).",
             reboot_required=True),
    ParamDef("CAM_HFOV", ParamType.REAL32, 70.0, 20.0, 150.0, "deg",
             "Camera horizontal field of view.", reboot_required=True),
    ParamDef("CAM_RATE", ParamType.REAL32, 10.0, 1.0, 60.0, "Hz", "Camera frame rate.",
             reboot_required=True),
    ParamDef("CAM_POS_X", ParamType.REAL32, 0.5, -1.0, 1.0, "m",
             "Camera mount: distance forward of the hull's centre.", reboot_required=True),
    ParamDef("CAM_POS_Z", ParamType.REAL32, 0.3, 0.0, 2.0, "m",
             "Camera mount: height above the waterline.", reboot_required=True),
    ParamDef("CAM_TILT", ParamType.REAL32, 2.0, -30.0, 30.0, "deg",
             "Camera mount: tilt below the horizontal.", reboot_required=True),
)


@dataclass(frozen=True)
class CameraConfig:
    width_px: int
    height_px: int
    hfov_deg: float
    rate_hz: float
    mount_forward_m: float
    mount_height_m: float
    tilt_down_deg: float

    @classmethod
    def from_params(cls, params: ParamStore) -> CameraConfig:
        p = params.get
        return cls(int(p("CAM_WIDTH")), int(p("CAM_HEIGHT")), p("CAM_HFOV"), p("CAM_RATE"),
                   p("CAM_POS_X"), p("CAM_POS_Z"), p("CAM_TILT"))
