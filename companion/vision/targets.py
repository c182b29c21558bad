"""Which boat the camera looks for: a reference image, and its detector, per system id.

In a chain each dock is with another boat (paper section 3), and each boat carries its
own artwork, so the detector's reference follows the dock's partner
(`VisionPipeline.aim`). On a boat the references are a folder of `<sysid>.png` photos
(`[camera] references`); in SITL the composition root hands the simulator's printed
markers over as arrays. Detectors are built on first use and kept: building one
computes the reference's features at every scale.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from companion.vision.detector import Detector
from companion.vision.reference import ReferenceError, ReferenceImage

ReferenceFor = Callable[[int], ReferenceImage | None]
"""The reference image of system id N's artwork, or None when there is none."""


class TargetMarkers:
    def __init__(self, reference_for: ReferenceFor,
                 make_detector: Callable[[ReferenceImage], Detector]) -> None:
        self.reference_for = reference_for
        self.make_detector = make_detector
        self._detectors: dict[int, Detector] = {}

    def add(self, system_id: int, detector: Detector) -> None:
        """`detector` looks for boat `system_id` (one already built for it)."""
        self._detectors.setdefault(system_id, detector)

    def detector(self, system_id: int) -> Detector | None:
        """The detector for boat `system_id`'s artwork, or None when it has no reference."""
        if system_id not in self._detectors:
            reference = self.reference_for(system_id)
            if reference is None:
                return None
            self._detectors[system_id] = self.make_detector(reference)
        return self._detectors[system_id]

    @classmethod
    def folder(cls, path: Path, make_detector: Callable[[ReferenceImage], Detector]
               ) -> TargetMarkers:
        """`<sysid>.png` in `path` for each boat; a missing or unreadable file is no
        reference (the dock then keeps the detector it had, and says so)."""
        if not path.is_dir():
            raise ReferenceError(f"{path}: no such folder of reference images")

        def load(system_id: int) -> ReferenceImage | None:
            file = path / f"{system_id}.png"
            if not file.is_file():
                return None
            return ReferenceImage.load(file)

        return cls(load, make_detector)
