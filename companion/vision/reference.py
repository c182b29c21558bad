"""Reference images of the target: the flat artwork it carries, from a photo or the simulator.

The detector matches a frame against this picture. In SITL it is the simulator's printed
marker (handed over as an array by the composition root: the companion never imports the
simulator); on the water, a photo of the real boat's artwork, cropped to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

MIN_SIDE_PX = 24
"""A smaller picture has too few keypoints to match."""


class ReferenceError(ValueError):
    pass


@dataclass(frozen=True)
class ReferenceImage:
    gray: np.ndarray
    """The artwork, grey (uint8): the detector's features are computed on intensity."""
    name: str

    @classmethod
    def from_array(cls, image: np.ndarray, name: str) -> ReferenceImage:
        """From a BGR or grey uint8 image."""
        if image.dtype != np.uint8 or image.ndim not in (2, 3):
            raise ReferenceError(f"reference {name}: expected a uint8 BGR or grey image, "
                                 f"got {image.dtype} of shape {image.shape}")
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if min(gray.shape) < MIN_SIDE_PX:
            raise ReferenceError(f"reference {name}: {gray.shape[1]}×{gray.shape[0]} px is "
                                 f"too small (need ≥ {MIN_SIDE_PX} px a side)")
        return cls(np.ascontiguousarray(gray), name)

    @classmethod
    def load(cls, path: Path) -> ReferenceImage:
        """A photo (PNG, JPEG, …) of the target's artwork, cropped to it."""
        if not path.is_file():
            raise ReferenceError(f"{path}: no such reference image")
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise ReferenceError(f"{path}: not an image OpenCV can read")
        return cls.from_array(image, str(path))

    @property
    def corners_px(self) -> np.ndarray:
        """Top-left, top-right, bottom-right, bottom-left of the artwork (x, y)."""
        h, w = self.gray.shape
        return np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32)
