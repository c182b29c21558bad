"""Where the target's hull colour is in a frame: the salient orange the paper's boats carry.

The tracker learns its hue histogram from the detector's box; this module holds the
prior colour band used before that, to propose where a detector should look and to grow
a detected marker into the whole hull's box (the box the scale table is built on).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

Box = tuple[int, int, int, int]
"""x0, y0, x1, y1 in pixels, x1 and y1 exclusive."""


@dataclass(frozen=True)
class HueBand:
    """A colour in OpenCV's HSV (hue 0–180): the hull's paint, and how vivid it must be."""

    hue_lo: int = 4
    hue_hi: int = 26
    saturation_min: int = 180
    """Water reaches S ≈ 150 (blue-grey, 120–160 in blue over 60–70 in red); the paint 255."""
    value_min: int = 60

    def mask(self, image_bgr: np.ndarray) -> np.ndarray:
        hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
        return cv2.inRange(hsv, (self.hue_lo, self.saturation_min, self.value_min),
                           (self.hue_hi, 255, 255))


ORANGE = HueBand()
_CLOSE = np.ones((3, 3), np.uint8)
MIN_BLOB_PX = 40
"""A hull at 10 m covers about 45 × 18 px: smaller blobs are glare or noise."""


def blobs(mask: np.ndarray, min_area_px: int = MIN_BLOB_PX) -> list[Box]:
    """Boxes of the mask's connected regions, largest first."""
    n, _labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    found = [(int(stats[i, cv2.CC_STAT_AREA]), (int(stats[i, 0]), int(stats[i, 1]),
              int(stats[i, 0] + stats[i, 2]), int(stats[i, 1] + stats[i, 3])))
             for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= min_area_px]
    return [box for _, box in sorted(found, key=lambda f: -f[0])]


def hull_box(image_bgr: np.ndarray, around: Box, band: HueBand = ORANGE,
             margin: float = 0.6, rounds: int = 3) -> Box | None:
    """The box of the hull-coloured region that holds or touches `around`.

    Searched in `around` grown by `margin` of its size each way, and again around what
    was found while the region still reaches the search's edge (a hull seen obliquely
    runs on past its marked face); the regions that meet the box are joined (the
    marker's grey leaves a hole, or splits thin rims).
    """
    h, w = image_bgr.shape[:2]
    found_box: Box | None = None
    box = around
    for _ in range(rounds):
        x0, y0, x1, y1 = grow(box, margin, w, h)
        if x1 - x0 < 2 or y1 - y0 < 2:
            return found_box
        # Closed by a 3 px square: the faces' shades meet across an anti-aliased seam.
        mask = cv2.morphologyEx(band.mask(image_bgr[y0:y1, x0:x1]), cv2.MORPH_CLOSE, _CLOSE)
        found = [(bx0 + x0, by0 + y0, bx1 + x0, by1 + y0)
                 for bx0, by0, bx1, by1 in blobs(mask, 4)]
        meeting = [b for b in found if overlaps(b, box)]
        if not meeting:
            return found_box
        found_box = union(meeting)
        reaches_edge = ((found_box[0] <= x0 and x0 > 0) or (found_box[1] <= y0 and y0 > 0)
                        or (found_box[2] >= x1 and x1 < w) or (found_box[3] >= y1 and y1 < h))
        if not reaches_edge or found_box == box:
            return found_box
        box = found_box
    return found_box


def grow(box: Box, margin: float, width_px: int, height_px: int, pad_px: int = 4) -> Box:
    """`box` grown by `margin` of its width and height on every side, clipped to the image."""
    x0, y0, x1, y1 = box
    dx, dy = round(margin * (x1 - x0)) + pad_px, round(margin * (y1 - y0)) + pad_px
    return (max(0, x0 - dx), max(0, y0 - dy), min(width_px, x1 + dx), min(height_px, y1 + dy))


def overlaps(a: Box, b: Box) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def union(boxes: list[Box]) -> Box:
    return (min(b[0] for b in boxes), min(b[1] for b in boxes), max(b[2] for b in boxes),
            max(b[3] for b in boxes))


def centre(box: Box) -> tuple[float, float]:
    return ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)


def inside(point: tuple[float, float], box: Box) -> bool:
    return box[0] <= point[0] < box[2] and box[1] <= point[1] < box[3]
