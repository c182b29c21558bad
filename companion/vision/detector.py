"""Detection: find the reference artwork in a frame by features and a robust homography.

The paper's detector (Sec. 4.1): FAST keypoints (Rosten and Drummond 2006), SIFT
descriptors (Lowe 2004), and PROSAC (Chum and Matas 2005) over matches ordered by
quality. "Feature independence" means any keypoint/descriptor pair fits the same
pipeline: ORB stands beside SIFT behind one `Detector` interface.

Speed (the issue's ≥ 20 Hz on one core) comes from looking only where the target can be:
1. a search window: the caller's (around the tracker's or the last position), else
   the whole frame; inside it the hull-coloured blobs first, then the window itself;
2. a pyramid level chosen from the target's apparent size (its range): each window
   is resampled so the target is about `WORKING_HEIGHT_PX` tall, which is also where
   the reference's scales are, and which lets a 20 px marker at 8 m be matched at all;
3. a bounded keypoint budget: the `KEYPOINT_BUDGET` strongest corners per window.

Descriptors are upright (angle 0): the artwork is painted level on the hull and the
boat rolls a few degrees, well inside a SIFT bin; orientation assignment would only add
ambiguity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from companion.vision.hull import ORANGE, Box, HueBand, blobs, grow, hull_box
from companion.vision.reference import ReferenceImage

REFERENCE_SCALES = (1.5, 1.0, 0.7, 0.5, 0.35, 0.25)
"""The reference's artwork (96 px high in SITL) resampled to cover 24–144 px targets."""
WORKING_HEIGHT_PX = 90.0
"""A window is resampled so the hull in it is about this tall (inside the reference's span)."""
ZOOMS = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8)
"""The pyramid levels a window may be resampled to, √2 apart (2.8× reaches a 20 px hull
at 8 m)."""
MARKER_OVER_HULL = 0.85
"""The artwork's height over the hull's in the image (`sim.camera.MARKER_FILL`: a real
boat's artwork is measured the same way)."""
HULL_HEIGHT_SLACK = 1.4
"""A coloured region taller than this times the hull height the artwork implies is two
hulls in the image: a nearer one, of the same colour, overlaps."""
HULL_WIDTH_MAX = 4.0
"""… or wider than this times the artwork (a hull is ≈ 2.2 artworks long, seen from its side)."""
SCALE_SPAN = 1.6
"""At a known level, only reference scales within this factor of the expected artwork
height are matched: fewer, likelier candidates and a quarter of the matching cost."""
KEYPOINT_BUDGET = 300
FAST_THRESHOLD = 8
"""Low: the artwork's blobs are soft, and sensor noise is σ ≈ 3 grey levels."""
SIFT_SIZE_PX = 5.0
"""The descriptor's support at the working scale (measured best of 5–10 px on the marker)."""
RATIO = 0.8
"""Lowe's ratio test: best over second-best descriptor distance."""
MIN_INLIERS = 8
REPROJECTION_PX = 3.0
"""PROSAC's inlier threshold, in working-scale pixels."""
MAX_PROPOSALS = 4


@dataclass(frozen=True)
class Detection:
    quad_px: np.ndarray
    """The reference's corners in the frame: top-left, top-right, bottom-right, bottom-left."""
    box_px: Box
    """The whole target's box: the hull-coloured region around the artwork (else the quad's)."""
    inliers: int
    matches: int

    @property
    def centroid_px(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box_px
        return ((x0 + x1) / 2, (y0 + y1) / 2)


class Detector(Protocol):
    name: str

    def detect(self, image_bgr: np.ndarray, window: Box | None = None,
               target_height_px: float | None = None) -> Detection | None:
        """The target in `window` (None: the whole frame), expected about
        `target_height_px` tall (None: unknown), or None when it is not seen."""
        ...


class FeatureDetector:
    """Keypoints, descriptors, the ratio test, PROSAC: shared by SIFT and ORB."""

    name = "features"
    norm = cv2.NORM_L2

    def __init__(self, reference: ReferenceImage, band: HueBand = ORANGE,
                 budget: int = KEYPOINT_BUDGET) -> None:
        self.reference = reference
        self.band = band
        self.budget = budget
        self._matcher = cv2.BFMatcher(self.norm)
        self._levels: list[tuple[float, np.ndarray, np.ndarray]] = []
        """Per reference scale: its artwork height (px), keypoints (artwork px), descriptors."""
        for s in REFERENCE_SCALES:
            level = cv2.resize(reference.gray, None, fx=s, fy=s,
                               interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
            kps, d = self.features(level)
            if d is None:
                continue
            self._levels.append((level.shape[0], np.float32([kp.pt for kp in kps]) / s, d))
        if not self._levels:
            raise ValueError(f"reference {reference.name}: no features found in it")
        self._sets: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}

    def _reference_set(self, artwork_px: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Keypoints and descriptors of the reference scales near `artwork_px` (None: all)."""
        if artwork_px is None:
            chosen = self._levels
        else:
            chosen = [lv for lv in self._levels
                      if 1 / SCALE_SPAN <= lv[0] / artwork_px <= SCALE_SPAN]
            if not chosen:  # beyond the reference's span: its nearest scale
                chosen = [min(self._levels, key=lambda lv: abs(math.log(lv[0] / artwork_px)))]
        key = tuple(lv[0] for lv in chosen)
        if key not in self._sets:
            self._sets[key] = (np.concatenate([lv[1] for lv in chosen]),
                               np.concatenate([lv[2] for lv in chosen]))
        return self._sets[key]

    def features(self, gray: np.ndarray) -> tuple[list[cv2.KeyPoint], np.ndarray | None]:
        raise NotImplementedError

    def detect(self, image_bgr: np.ndarray, window: Box | None = None,
               target_height_px: float | None = None) -> Detection | None:
        h, w = image_bgr.shape[:2]
        x0, y0, x1, y1 = region = window if window is not None else (0, 0, w, h)
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
        # The hull-coloured blobs in the region first, each at the level its size asks
        # for; then the region itself, at the level the expected size asks for.
        found_blobs = [(bx0 + x0, by0 + y0, bx1 + x0, by1 + y0) for bx0, by0, bx1, by1
                       in blobs(self.band.mask(image_bgr[y0:y1, x0:x1]))[:MAX_PROPOSALS]]
        tries = [(grow(b, 0.3, w, h), float(b[3] - b[1])) for b in found_blobs]
        tries.append((region, target_height_px))
        for box, hull_px in tries:
            found = self._detect_in(image_bgr, gray, box, hull_px)
            if found is not None:
                return found
        return None

    def _detect_in(self, image_bgr: np.ndarray, gray: np.ndarray, window: Box,
                   hull_px: float | None) -> Detection | None:
        """Match in `window`, resampled for a hull `hull_px` tall (None: unknown, as it is)."""
        x0, y0, x1, y1 = window
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        zoom = 1.0 if hull_px is None else level_for(hull_px)
        ref_pts, ref_desc = self._reference_set(
            None if hull_px is None else MARKER_OVER_HULL * hull_px * zoom)
        roi = gray[y0:y1, x0:x1]
        if zoom != 1.0:
            roi = cv2.resize(roi, None, fx=zoom, fy=zoom,
                             interpolation=cv2.INTER_AREA if zoom < 1 else cv2.INTER_LINEAR)
        kps, desc = self.features(roi)
        if desc is None or len(kps) < MIN_INLIERS:
            return None
        pairs = self._matcher.knnMatch(desc, ref_desc, k=2)
        good = [(p[0].distance / max(p[1].distance, 1e-6), p[0]) for p in pairs
                if len(p) == 2 and p[0].distance < RATIO * p[1].distance]
        if len(good) < MIN_INLIERS:
            return None
        good.sort(key=lambda g: g[0])  # PROSAC samples the best-ranked matches first
        src = ref_pts[[m.trainIdx for _, m in good]]
        dst = np.float32([kps[m.queryIdx].pt for _, m in good]) / zoom + np.float32([x0, y0])
        H, mask = cv2.findHomography(src, dst, cv2.USAC_PROSAC, REPROJECTION_PX / zoom)
        if H is None or mask is None or int(mask.sum()) < MIN_INLIERS:
            return None
        quad = cv2.perspectiveTransform(self.reference.corners_px[None], H)[0]
        if not plausible(quad):
            return None
        qx0, qy0 = np.floor(quad.min(axis=0)).astype(int)
        qx1, qy1 = np.ceil(quad.max(axis=0)).astype(int)
        h, w = image_bgr.shape[:2]
        marker_box = (max(0, int(qx0)), max(0, int(qy0)), min(w, int(qx1)), min(h, int(qy1)))
        if marker_box[0] >= marker_box[2] or marker_box[1] >= marker_box[3]:
            return None
        size = (float(qx1 - qx0), float(qy1 - qy0))  # uncut by the frame's edge
        return Detection(quad, self._hull_around(image_bgr, marker_box, size),
                         int(mask.sum()), len(good))

    def _hull_around(self, image_bgr: np.ndarray, marker_box: Box,
                     marker_size_px: tuple[float, float]) -> Box:
        """The hull's box around the artwork: its coloured region, if that is the shape one
        hull can have around it; else (another hull of the same colour touches it in the
        image, or none is found) the box one hull would have, from the artwork's."""
        h, w = image_bgr.shape[:2]
        mx0, my0, mx1, my1 = marker_box
        mw, mh = marker_size_px
        grown = hull_box(image_bgr, marker_box, self.band)
        if grown is not None and grown[3] - grown[1] <= HULL_HEIGHT_SLACK * mh / MARKER_OVER_HULL \
                and grown[2] - grown[0] <= HULL_WIDTH_MAX * mw:
            return grown
        half_h = 0.5 * mh / MARKER_OVER_HULL
        half_w = 0.5 * mw / MARKER_OVER_HULL
        cx, cy = (mx0 + mx1) / 2, (my0 + my1) / 2
        return (max(0, round(cx - half_w)), max(0, round(cy - half_h)),
                min(w, round(cx + half_w)), min(h, round(cy + half_h)))


def level_for(target_height_px: float) -> float:
    """The pyramid level that brings a hull `target_height_px` tall to the working size:
    the level from the range estimate, since a hull's height in the image is the scale
    table's function of range."""
    want = WORKING_HEIGHT_PX / max(target_height_px, 1.0)
    return min(ZOOMS, key=lambda z: abs(math.log(z / want)))


def plausible(quad: np.ndarray) -> bool:
    """A homography of a flat board seen from in front: convex, not folded, not a sliver."""
    if not cv2.isContourConvex(quad.astype(np.float32).reshape(-1, 1, 2)):
        return False
    sides = np.linalg.norm(quad - np.roll(quad, -1, axis=0), axis=1)
    if sides.min() < 4.0:
        return False
    # opposite sides of a board seen within ±75° of square-on differ by less than 5×
    return bool(max(sides[0] / sides[2], sides[2] / sides[0],
                    sides[1] / sides[3], sides[3] / sides[1]) < 5.0)


class FastSiftDetector(FeatureDetector):
    """The paper's detector: FAST corners described by SIFT, matched by L2 distance."""

    name = "fast+sift"
    norm = cv2.NORM_L2

    def __init__(self, reference: ReferenceImage, band: HueBand = ORANGE,
                 budget: int = KEYPOINT_BUDGET) -> None:
        self._fast = cv2.FastFeatureDetector_create(FAST_THRESHOLD, nonmaxSuppression=True)
        self._sift = cv2.SIFT_create()
        super().__init__(reference, band, budget)

    def features(self, gray: np.ndarray) -> tuple[list[cv2.KeyPoint], np.ndarray | None]:
        corners = sorted(self._fast.detect(gray), key=lambda k: -k.response)[:self.budget]
        kps = [cv2.KeyPoint(k.pt[0], k.pt[1], SIFT_SIZE_PX, 0.0, k.response) for k in corners]
        if not kps:
            return [], None
        kps, desc = self._sift.compute(gray, kps)
        return list(kps), desc


class OrbDetector(FeatureDetector):
    """The fast alternative: ORB (oriented FAST, rotated BRIEF), matched by Hamming distance."""

    name = "orb"
    norm = cv2.NORM_HAMMING

    def __init__(self, reference: ReferenceImage, band: HueBand = ORANGE,
                 budget: int = KEYPOINT_BUDGET) -> None:
        # One pyramid level (ours is chosen from range) and a small patch: the artwork's
        # image may be only 40 px high after resampling.
        self._orb = cv2.ORB_create(nfeatures=budget, nlevels=1, edgeThreshold=11,
                                   patchSize=11, fastThreshold=FAST_THRESHOLD)
        super().__init__(reference, band, budget)

    def features(self, gray: np.ndarray) -> tuple[list[cv2.KeyPoint], np.ndarray | None]:
        kps, desc = self._orb.detectAndCompute(gray, None)
        return list(kps), desc


DETECTORS: dict[str, type[FeatureDetector]] = {"fast+sift": FastSiftDetector, "orb": OrbDetector}
