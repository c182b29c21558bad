"""Tracking: mean-shift on a hue back-projection, started from the detector's box.

The paper's fast loop (Sec. 4.1, Comaniciu et al. 2002): the target's colour histogram,
learnt where the detector found it, is back-projected into each new frame near the last
position; mean shift climbs to the mode of that likelihood. As in CamShift the window's
size then adapts, here to the extent of the hull-coloured region the mode sits in (the
box the scale table is built on), which follows a hull whose middle is the grey marker
better than CamShift's moment ellipse does.

Every hull of the paper's fleet is the same orange, so colour cannot tell two boats
apart; geometry can. The track is declared lost (Switch A then re-detects, and the
detector tells boats apart by their artwork) when:
- too little of the box is the target's colour (it left the frame, or is hidden);
- the box jumps in size from one frame to the next, or drifts far from its recent
  size: another hull has joined it in the image (a boat crossing in front).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from companion.vision.hull import (
    ORANGE,
    Box,
    HueBand,
    body_mask,
    grow,
    overlaps,
    trim_to_waterline,
    union,
)

HUE_BINS = 30
SEARCH_MARGIN = 0.5
"""The search window: the last box grown by half its size each way."""
LIKELIHOOD_MIN = 40
"""Back-projection (0–255) above which a pixel counts as the target's colour."""
MIN_AREA_PX = 30
FILL_LOST = 0.3
"""Lost below this fraction of the box's colour fill at the start (the marker's hole and
the hull's outline leave about half of a box lit)."""
JUMP_RATIO = 1.5
"""Lost when the box's area changes more than this in one frame (≤ 10 % at 10 Hz and
1 m/s, closing from 2 m)."""
DRIFT_RATIO = 1.8
"""Lost when the area strays this far from its average over about the last second."""
AREA_TAU_FRAMES = 10.0


@dataclass(frozen=True)
class TrackResult:
    box_px: Box
    confidence: float
    """0–1: colour fill against the start's, times size consistency against the recent
    average."""
    lost: bool
    reason: str = ""

    @property
    def centroid_px(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box_px
        return ((x0 + x1) / 2, (y0 + y1) / 2)


class HueTracker:
    """One target's mean-shift track; `start` on a box, then `update` every frame."""

    name = "mean-shift"

    def __init__(self, band: HueBand = ORANGE) -> None:
        self.band = band
        self._hist: np.ndarray | None = None
        self.box: Box | None = None
        self._fill0 = 1.0
        self._area_avg = 0.0
        self._area_last = 0.0

    @property
    def tracking(self) -> bool:
        return self.box is not None

    def start(self, image_bgr: np.ndarray, box: Box) -> bool:
        """Learn the hue histogram of the vivid pixels in `box`; False if there are none."""
        x0, y0, x1, y1 = box
        if x1 - x0 < 2 or y1 - y0 < 2:
            return False
        hsv = cv2.cvtColor(image_bgr[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        vivid = self._vivid(hsv)
        if cv2.countNonZero(vivid) < MIN_AREA_PX:
            return False
        hist = cv2.calcHist([hsv], [0], vivid, [HUE_BINS], [0, 180])
        cv2.normalize(hist, hist, 0, 255, cv2.NORM_MINMAX)
        self._hist = hist
        self.box = box
        lit = self._likely(hsv)
        self._fill0 = max(cv2.countNonZero(lit) / lit.size, 0.05)
        self._area_avg = self._area_last = float((x1 - x0) * (y1 - y0))
        return True

    def stop(self) -> None:
        self.box = None

    def update(self, image_bgr: np.ndarray) -> TrackResult:
        if self.box is None or self._hist is None:
            raise RuntimeError("update() before start()")
        h, w = image_bgr.shape[:2]
        last = self.box
        sx0, sy0, sx1, sy1 = grow(last, SEARCH_MARGIN, w, h)
        hsv = cv2.cvtColor(image_bgr[sy0:sy1, sx0:sx1], cv2.COLOR_BGR2HSV)
        likelihood = self._likely(hsv)
        window = (last[0] - sx0, last[1] - sy0, last[2] - last[0], last[3] - last[1])
        _, (wx, wy, ww, wh) = cv2.meanShift(likelihood, window, _CRITERIA)
        mode = (wx + sx0, wy + sy0, wx + ww + sx0, wy + wh + sy0)
        closed = cv2.morphologyEx(likelihood, cv2.MORPH_CLOSE, _CLOSE)
        n, _labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
        parts = [(int(stats[i, 0] + sx0), int(stats[i, 1] + sy0),
                  int(stats[i, 0] + stats[i, 2] + sx0), int(stats[i, 1] + stats[i, 3] + sy0))
                 for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= 4]
        meeting = [p for p in parts if overlaps(p, mode)]
        if not meeting:
            return self._lose(last, "no target colour near the last position")
        box = trim_to_waterline(body_mask(closed, hsv), union(meeting), (sx0, sy0), h)
        bx0, by0, bx1, by1 = box
        area = float((bx1 - bx0) * (by1 - by0))
        inner = likelihood[by0 - sy0:by1 - sy0, bx0 - sx0:bx1 - sx0]
        fill = cv2.countNonZero(inner) / max(inner.size, 1)
        if cv2.countNonZero(inner) < MIN_AREA_PX:
            return self._lose(box, "too small")
        if fill < FILL_LOST * self._fill0:
            return self._lose(box, f"colour fill {fill:.2f} of {self._fill0:.2f} at start")
        step = area / self._area_last
        if not 1 / JUMP_RATIO <= step <= JUMP_RATIO:
            return self._lose(box, f"size jumped ×{step:.2f} in one frame")
        drift = area / self._area_avg
        if not 1 / DRIFT_RATIO <= drift <= DRIFT_RATIO:
            return self._lose(box, f"size drifted ×{drift:.2f} from its recent average")
        self.box = box
        self._area_last = area
        self._area_avg += (area - self._area_avg) / AREA_TAU_FRAMES
        confidence = min(1.0, fill / self._fill0) * math.exp(-abs(math.log(drift)))
        return TrackResult(box, confidence, False)

    def _lose(self, box: Box, reason: str) -> TrackResult:
        self.box = None
        return TrackResult(box, 0.0, True, reason)

    def _vivid(self, hsv: np.ndarray) -> np.ndarray:
        return cv2.inRange(hsv, (0, self.band.saturation_min, self.band.value_min),
                           (180, 255, 255))

    def _likely(self, hsv: np.ndarray) -> np.ndarray:
        """The back-projection of the learnt histogram, on vivid pixels only, thresholded."""
        bp = cv2.calcBackProject([hsv], [0], self._hist, [0, 180], 1)
        bp &= self._vivid(hsv)
        _, lit = cv2.threshold(bp, LIKELIHOOD_MIN, 255, cv2.THRESH_BINARY)
        return lit


_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 1.0)
_CLOSE = np.ones((3, 3), np.uint8)
