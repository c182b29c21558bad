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
        return self.mask_hsv(cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV))

    def mask_hsv(self, hsv: np.ndarray) -> np.ndarray:
        return cv2.inRange(hsv, (self.hue_lo, self.saturation_min, self.value_min),
                           (self.hue_hi, 255, 255))


GREY_SATURATION_MAX = 40
"""The printed artwork is grey (S ≈ 0); the water (S ≈ 130–150) and the sky (≈ 70) are not."""


def body_mask(hull_mask: np.ndarray, hsv: np.ndarray) -> np.ndarray:
    """The hull's colour or the grey of its artwork: what stands between sky and water."""
    return hull_mask | cv2.inRange(hsv, (0, 0, 0), (180, GREY_SATURATION_MAX, 255))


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
        hsv = cv2.cvtColor(image_bgr[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        mask = cv2.morphologyEx(band.mask_hsv(hsv), cv2.MORPH_CLOSE, _CLOSE)
        found = [(bx0 + x0, by0 + y0, bx1 + x0, by1 + y0)
                 for bx0, by0, bx1, by1 in blobs(mask, 4)]
        meeting = [b for b in found if overlaps(b, box)]
        if not meeting:
            return found_box
        found_box = trim_to_waterline(body_mask(mask, hsv), union(meeting), (x0, y0), h)
        reaches_edge = ((found_box[0] <= x0 and x0 > 0) or (found_box[1] <= y0 and y0 > 0)
                        or (found_box[2] >= x1 and x1 < w) or (found_box[3] >= y1 and y1 < h))
        if not reaches_edge or found_box == box:
            return found_box
        box = found_box
    return found_box


WATERLINE_SLACK = 0.35
"""Columns whose lowest hull-coloured pixel is this fraction of the box's height above
the waterline belong to another hull, farther away (roll tilts a waterline by less)."""


def trim_to_waterline(mask: np.ndarray, box: Box, origin: tuple[int, int],
                      image_height_px: int) -> Box:
    """`box` cut to the columns whose hull (or artwork) pixels reach down to its waterline.

    A hull's waterline is one line in the image; a farther hull's is nearer the horizon,
    higher up. Where two hulls of one colour touch in the image, the columns of the
    farther one end above the nearer one's waterline and are cut away, keeping the run
    of columns around the lowest. `mask` (`body_mask`) has its (0, 0) at `origin`. A box
    the frame's bottom edge cuts is left whole: its waterline is not in the picture.
    """
    if box[3] >= image_height_px:
        return box
    ox, oy = origin
    x0, y0, x1, y1 = box[0] - ox, box[1] - oy, box[2] - ox, box[3] - oy
    sub = mask[y0:y1, x0:x1] > 0
    if sub.size == 0:
        return box
    rows = np.arange(sub.shape[0])[:, None]
    lowest = np.where(sub, rows, -1).max(axis=0)  # per column; −1 where none lit
    waterline = int(lowest.max())
    keep = lowest >= waterline - WATERLINE_SLACK * sub.shape[0]
    # the run of kept columns around the lowest column (gaps of a few px are seams)
    centre_col = int(np.argmax(lowest))
    left = right = centre_col
    gap_px = max(2, sub.shape[0] // 8)
    while left > 0 and (keep[max(0, left - gap_px):left].any()):
        left -= 1
    while right < len(keep) - 1 and (keep[right + 1:right + 1 + gap_px].any()):
        right += 1
    cols = np.flatnonzero(keep[left:right + 1]) + left
    nx0, nx1 = int(cols[0]) + x0, int(cols[-1]) + 1 + x0
    lit_rows = np.flatnonzero(sub[:, cols[0] - 0:cols[-1] + 1].any(axis=1))
    ny0, ny1 = int(lit_rows[0]) + y0, int(lit_rows[-1]) + 1 + y0
    return (nx0 + ox, ny0 + oy, nx1 + ox, ny1 + oy)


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
