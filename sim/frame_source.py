"""The simulator's side of the camera seam: a `FrameSource` fed by a simulated camera.

SITL renders each boat's camera when a frame is due (`Sitl`'s per-tick hook) and hands
the frame here; the companion's vision reads it as it would a `VideoCapture`. The ground
truth of the newest frame stays on this side, for tests and the recorder only.
"""

from __future__ import annotations

from companion.frames import Frame
from sim.camera import CameraFrame, TargetTruth


class SimFrameSource:
    def __init__(self) -> None:
        self._latest: Frame | None = None
        self._count = 0
        self.truth: list[TargetTruth] = []
        """The ground truth of the newest frame delivered."""
        self._pending_truth: list[TargetTruth] = []

    def push(self, frame: CameraFrame) -> None:
        """A frame the simulator rendered, captured at the sim time it was rendered."""
        self._latest = Frame(frame.image, frame.time_s, self._count)
        self._pending_truth = frame.targets
        self._count += 1

    def read(self) -> Frame | None:
        frame, self._latest = self._latest, None
        if frame is not None:
            self.truth = self._pending_truth
        return frame

    def close(self) -> None:
        self._latest = None
