"""The camera seam: frames in, each stamped with the moment it was captured.

Beside `companion.boards`: the companion sees its camera only through `FrameSource`.
In SITL the simulator implements it (`sim.frame_source`); on a boat it is an OpenCV
`VideoCapture` (`OpenCvFrameSource`), named in the `[camera]` table of `corral run`'s
config by a V4L2 index ("0"), a device or file path, or a GStreamer pipeline string.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Protocol

import cv2
import numpy as np

from companion.clock import Clock


@dataclass(frozen=True)
class Frame:
    """One BGR image and when it was captured (control clock, s)."""

    image_bgr: np.ndarray
    capture_s: float
    index: int
    """Frames counted from 0 by their source: a gap says frames were dropped."""


class FrameSource(Protocol):
    def read(self) -> Frame | None:
        """The newest frame since the last call, or None (never blocks)."""
        ...

    def close(self) -> None: ...


class CameraError(RuntimeError):
    pass


APIS = {"any": cv2.CAP_ANY, "v4l2": cv2.CAP_V4L2, "gstreamer": cv2.CAP_GSTREAMER,
        "ffmpeg": cv2.CAP_FFMPEG}
"""`[camera] api`: the VideoCapture backend, by name."""


def parse_device(device: str) -> int | str:
    """A V4L2 index ("0", "2") as an int; anything else (a path, a pipeline) as it is."""
    return int(device) if device.strip().isdigit() else device


class OpenCvFrameSource:
    """A `cv2.VideoCapture` read on its own thread; `read()` hands out the newest frame.

    VideoCapture's read blocks until the device delivers, so a thread grabs every frame
    and keeps only the newest: the control loop never waits on the camera, and a slow
    consumer sees the latest picture rather than a queue of old ones. The capture time
    is the clock's reading when the grab returned (the device's own stamps differ by
    driver; this one is the same clock the controller runs on).
    """

    def __init__(self, device: int | str, clock: Clock, api: str = "any") -> None:
        if api not in APIS:
            raise CameraError(f"camera api {api!r}: expected one of {', '.join(APIS)}")
        self._clock = clock
        self._capture = cv2.VideoCapture(device, APIS[api])
        if not self._capture.isOpened():
            raise CameraError(f"camera {device!r} (api {api}) could not be opened")
        self._lock = threading.Lock()
        self._latest: Frame | None = None
        self._count = 0
        self.ended = False
        """True once the device stopped delivering (unplugged, or the end of a file)."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._grab, name="corral-camera", daemon=True)
        self._thread.start()

    def _grab(self) -> None:
        while not self._stop.is_set():
            ok, image = self._capture.read()
            if not ok:
                self.ended = True
                return
            frame = Frame(image, self._clock.now_s(), self._count)
            self._count += 1
            with self._lock:
                self._latest = frame

    def read(self) -> Frame | None:
        with self._lock:
            frame, self._latest = self._latest, None
        return frame

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._capture.release()


def open_frame_source(camera_config: dict[str, Any], clock: Clock) -> OpenCvFrameSource:
    """The `[camera]` table's device (required) and api (default "any")."""
    if "device" not in camera_config:
        raise CameraError("camera: a device is needed (a V4L2 index, a path or a "
                          "GStreamer pipeline)")
    return OpenCvFrameSource(parse_device(str(camera_config["device"])), clock,
                             str(camera_config.get("api", "any")))
