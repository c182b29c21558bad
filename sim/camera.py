"""A forward camera on a simulated boat that renders what it sees, with ground truth.

Pinhole model (OpenCV convention: x right, y down, z forward), mounted at the bow,
moved by the boat's heading, roll and pitch. Each frame is a real BGR image: sky
above the horizon, textured water with sun glare below it, and every other boat as
a salient orange hull, drawn far to near so nearer hulls occlude farther ones. Of
each hull only the faces that look at the camera are painted, cut at a near plane
rather than dropped when close; its sides and transom carry the boat's printed
marker (`marker_image`, the artwork a detector matches) in true perspective. Then
motion blur from the yaw rate, a slowly drifting exposure, and fresh sensor noise.
Ground truth (bounding box, range, bearing, centroid) comes with every frame.

Rendering lives here, outside the world: the physics never imports it, and a world
renders only when a camera's frame is due.
"""

from __future__ import annotations

import functools
import math
import statistics
import weakref
from dataclasses import dataclass, field

import cv2
import numpy as np

from sim.environment import GaussMarkov
from sim.world import SimBoat, World

ORANGE_BGR = np.array([0, 110, 255], dtype=np.float32)
NEAR_M = 0.01
"""The near clipping plane: geometry nearer than this is cut away, the rest still drawn."""
MARKER_MIN_FACE_M = 0.45
"""Sides and the transom carry a marker; the short bow faces do not."""
MARKER_FILL = 0.85
"""The most of a face's width or height the marker covers."""
MARKER_ASPECT = 1.5
"""The printed marker's width over its height."""
MARKER_HEIGHT_PX = 96
"""The printed marker's artwork height."""
MARKER_BLOBS = (6, 9)
"""Rows and columns of the marker's coarse blobs (the fine ones are twice as many)."""
_SHIFT = 4
"""Fractional bits of the fixed-point pixel coordinates given to OpenCV's fill."""
_AA_SPREAD_PX = 0.78
"""How far OpenCV's anti-aliased fill spreads past a polygon's edge (measured: 0.75–0.8
px, for pixel centres at whole coordinates); faces are shrunk by it before the fill."""
_FRAME_EPS = 1e-6
"""Frames of slack in `due()`, for a clock summed from float steps."""
_HULL_CACHE: weakref.WeakKeyDictionary[World, tuple[int, dict[int, _HullGeometry]]] = (
    weakref.WeakKeyDictionary())


@dataclass(frozen=True)
class CameraSpec:
    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 70.0
    rate_hz: float = 10.0
    mount_forward_m: float = 0.5
    mount_height_m: float = 0.3
    tilt_down_deg: float = 2.0
    exposure_s: float = 0.02
    noise_sigma: float = 3.0
    sun_azimuth_deg: float = 200.0

    def __post_init__(self) -> None:
        if self.width_px < 1 or self.height_px < 1:
            raise ValueError(f"camera image must be at least 1×1 px, got "
                             f"{self.width_px}×{self.height_px}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"camera field of view must be in (0, 180) deg, got {self.hfov_deg}")
        if not self.rate_hz > 0.0:
            raise ValueError(f"camera frame rate must be positive, got {self.rate_hz} Hz")
        if self.noise_sigma < 0.0:
            raise ValueError(f"sensor noise sigma must be non-negative, got {self.noise_sigma}")

    @property
    def fx_px(self) -> float:
        return (self.width_px / 2) / math.tan(math.radians(self.hfov_deg) / 2)


@dataclass(frozen=True)
class TargetTruth:
    boat_index: int
    bbox_px: tuple[int, int, int, int]
    """x0, y0, x1, y1 (exclusive), clipped to the image."""
    centroid_px: tuple[float, float]
    """Where the hull's centre (half freeboard) projects, before any injected error."""
    range_m: float
    bearing_rad: float
    """Clockwise from the camera's axis, in the horizontal plane."""
    injected_error_px: float
    occluded_by: tuple[int, ...]


@dataclass
class CameraFrame:
    time_s: float
    boat_index: int
    image: np.ndarray
    targets: list[TargetTruth] = field(default_factory=list)


@dataclass(frozen=True)
class _HullGeometry:
    """One hull's surfaces in (east, north, up), for one step."""

    sides_enu: np.ndarray
    """Side i's corners, from outside: waterline at vertices i and i+1 of the outline
    (anticlockwise seen from above), then the deck edge above them."""
    deck_enu: np.ndarray
    """The deck's outline."""
    normal_en: np.ndarray
    """Each side's outward horizontal unit normal."""
    marker_enu: dict[int, np.ndarray]
    """Side → the marker's corners: top-left, top-right, bottom-right, bottom-left from outside."""


@dataclass
class _Face:
    uv: np.ndarray
    """The visible part's outline in pixels."""
    shade: float
    marker_cam: np.ndarray | None
    """The marker's corners in the camera frame, if the face carries one."""


@functools.lru_cache(maxsize=256)
def marker_image(boat_index: int, height_px: int = MARKER_HEIGHT_PX) -> np.ndarray:
    """A boat's printed marker: seeded high-contrast blobs at two scales in a black frame.

    This is the flat artwork painted on the hull, `MARKER_ASPECT` wide by one high, and
    the reference a detector matches. Blobs at several scales give SIFT many distinctive
    keypoints at any range; a regular grid of cells would repeat itself and defeat the
    matcher's ratio test.
    """
    rng = np.random.default_rng(1000 + boat_index)
    size = (round(MARKER_ASPECT * height_px), height_px)
    rows, cols = MARKER_BLOBS
    coarse = cv2.resize(rng.random((rows, cols)).astype(np.float32), size,
                        interpolation=cv2.INTER_CUBIC)
    fine = cv2.resize(rng.random((2 * rows, 2 * cols)).astype(np.float32), size,
                      interpolation=cv2.INTER_CUBIC)
    tex = 0.6 * coarse + 0.4 * fine
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    img = (np.clip((tex - 0.5) * 2.2 + 0.5, 0, 1) * 255).astype(np.uint8)
    border = max(2, height_px // 16)
    img[:border, :] = img[-border:, :] = img[:, :border] = img[:, -border:] = 0
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


class Camera:
    def __init__(self, world: World, boat: SimBoat, spec: CameraSpec = CameraSpec(),
                 image_noise_px: float = 0.0) -> None:
        self.world, self.boat, self.spec = world, boat, spec
        self.image_noise_px = image_noise_px
        self.rng = np.random.default_rng(world._seed_seq.spawn(1)[0])
        self._gain = GaussMarkov(0.12, 20.0, self.rng)
        w, h = spec.width_px, spec.height_px
        self.fx = self.fy = spec.fx_px
        self.cx, self.cy = w / 2, h / 2
        self._focal_px = np.array([self.fx, self.fy])
        self._principal_px = np.array([self.cx, self.cy])
        self._noise_lut = _noise_table(spec.noise_sigma)
        self._noise_gray = np.empty((h, w), np.uint8)
        self._noise_bgr = np.empty((h, w, 3), np.uint8)
        self._next_frame = math.floor(world.time_s * spec.rate_hz + _FRAME_EPS) + 1
        self._last_frame_s: float | None = None
        self._build_panorama()

    def due(self) -> bool:
        """True once for each frame time k / rate_hz that the sim clock has reached.

        A frame falls on the first step at or after k / rate_hz, so over any span the
        frame count is rate_hz times the span to within one, whatever the step.
        """
        frames = self.world.time_s * self.spec.rate_hz + _FRAME_EPS
        if frames < self._next_frame:
            return False
        self._next_frame = math.floor(frames) + 1
        return True

    # ------------------------------------------------------------ geometry
    def _pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera position (east, north, up) and the world→camera rotation matrix."""
        body = self.boat.hull.body
        psi = self.boat.hull.heading_rad
        f_en = np.array([math.sin(psi), math.cos(psi)])
        pos = np.array([*(np.array(body.position) + self.spec.mount_forward_m * f_en),
                        self.spec.mount_height_m])
        # world (e, n, up) → level heading frame (fwd, stbd, down)
        r_level = np.array([[math.sin(psi), math.cos(psi), 0.0],
                            [math.cos(psi), -math.sin(psi), 0.0],
                            [0.0, 0.0, -1.0]])
        phi, theta = self.boat.roll_rad, self.boat.pitch_rad + math.radians(
            -self.spec.tilt_down_deg)
        # level frame → body frame: rotate by pitch θ about y, then roll φ about x
        ry = np.array([[math.cos(theta), 0, -math.sin(theta)], [0, 1, 0],
                       [math.sin(theta), 0, math.cos(theta)]])
        rx = np.array([[1, 0, 0], [0, math.cos(phi), math.sin(phi)],
                       [0, -math.sin(phi), math.cos(phi)]])
        # body (fwd, stbd, down) → camera (x right = stbd, y down, z forward = fwd)
        r_cam = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], dtype=float)
        return pos, r_cam @ rx @ ry @ r_level

    def _project(self, pts_enu: np.ndarray, pos: np.ndarray,
                 rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pc = (pts_enu - pos) @ rot.T
        z = pc[:, 2]
        safe = np.where(z > 1e-3, z, 1e-3)
        uv = np.stack([self.cx + self.fx * pc[:, 0] / safe, self.cy + self.fy * pc[:, 1] / safe],
                      axis=1)
        return uv, z

    # ------------------------------------------------------------ rendering
    def render(self) -> CameraFrame:
        pos, rot = self._pose()
        img = self._background(pos, rot)
        targets = self._draw_boats(img, pos, rot)
        img = self._camera_effects(img)
        return CameraFrame(self.world.time_s, self.boat.index, img, targets)

    def _background(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Sky and water: a slice of the pre-rendered panorama, turned by the roll."""
        sp = self.spec
        h, w = sp.height_px, sp.width_px
        psi = self.boat.hull.heading_rad
        # The horizon: where directions with no vertical component project.
        far = 1e5
        pts = np.array([[pos[0] + far * math.sin(d), pos[1] + far * math.cos(d), pos[2]]
                        for d in (psi - 0.5, psi, psi + 0.5)])
        uv, _ = self._project(pts, pos, rot)
        tilt = math.atan2(uv[2, 1] - uv[0, 1], uv[2, 0] - uv[0, 0])
        v_h = int(np.clip(round(uv[1, 1]), -h // 2, h + h // 2))
        shift = int((psi / (2 * math.pi)) * w * 6 + pos[0] * 40 + pos[1] * 25) % w
        # A horizon above or below the frame (steep tilt, a big pitch) shows only water or
        # only sky: the panorama's edge rows carry on as the scene would.
        top = min(max(self._horizon_row - v_h, 0), self._panorama.shape[0] - h)
        img = self._panorama[top:top + h, shift:shift + w].copy()
        if abs(tilt) > math.radians(0.2):  # below that the turn moves no pixel that matters
            turn = cv2.getRotationMatrix2D((self.cx, float(v_h)), -math.degrees(tilt), 1.0)
            img = cv2.warpAffine(img, turn, (w, h), flags=cv2.INTER_NEAREST,
                                 borderMode=cv2.BORDER_REPLICATE)
        # Sun glare on the water below the sun's azimuth.
        rel = math.remainder(math.radians(sp.sun_azimuth_deg) - psi, 2 * math.pi)
        if abs(rel) < math.radians(sp.hfov_deg) * 0.6:
            gu = int(self.cx + self.fx * math.tan(rel))
            gv = v_h + int(0.12 * h)
            gw, gh = self._glare.shape[1] // 2, self._glare.shape[0] // 2
            x0, x1 = max(0, gu - gw), min(w, gu + gw)
            y0, y1 = max(0, gv - gh), min(h, gv + gh)
            if x0 < x1 and y0 < y1:
                patch = self._glare[y0 - gv + gh:y1 - gv + gh, x0 - gu + gw:x1 - gu + gw]
                img[y0:y1, x0:x1] = cv2.add(img[y0:y1, x0:x1], patch)
        return img

    def _build_panorama(self) -> None:
        """Sky over water, two frames high and wide, rendered once; frames are slices."""
        h, w = self.spec.height_px, self.spec.width_px
        rows = np.arange(2 * h, dtype=np.float32)[:, None]
        self._horizon_row = h
        above = np.clip((h - rows) / h, 0, 1)
        below = np.clip((rows - h) / h, 0, 1)
        tex = self.rng.normal(0, 1, (h // 2 + 2, w // 2 + 2)).astype(np.float32)
        tex = cv2.resize(cv2.GaussianBlur(tex, (0, 0), 1.5), (2 * w, h)) * 14
        pano = np.empty((2 * h, 2 * w, 3), np.float32)
        pano[:h, :, 0] = 235 - 60 * above[:h]
        pano[:h, :, 1] = 200 - 40 * above[:h]
        pano[:h, :, 2] = 170 - 30 * above[:h]
        pano[h:, :, 0] = 120 + 40 * below[h:] + tex
        pano[h:, :, 1] = 95 + 25 * below[h:] + tex
        pano[h:, :, 2] = 60 + 10 * below[h:] + 0.6 * tex
        self._panorama = np.clip(pano, 0, 255).astype(np.uint8)
        gy, gx = np.mgrid[-h // 8:h // 8, -w // 5:w // 5].astype(np.float32)
        blob = 110 * np.exp(-((gx / (0.12 * w)) ** 2 + (gy / (0.06 * h)) ** 2))
        self._glare = cv2.merge([blob.astype(np.uint8)] * 3)

    def _hull_geometry(self, boat: SimBoat) -> _HullGeometry:
        """The hull's sides, deck and markers in (east, north, up) for the current step.

        Shared by every camera in the world: computed once per boat per step.
        """
        step, cache = _HULL_CACHE.get(self.world, (-1, {}))
        if step != self.world.step_count:
            cache = {}
            _HULL_CACHE[self.world] = (self.world.step_count, cache)
        geometry = cache.get(boat.index)
        if geometry is None:
            geometry = cache[boat.index] = _hull_geometry(boat)
        return geometry

    def _draw_boats(self, img: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> list[TargetTruth]:
        h, w = img.shape[:2]
        others = [b for b in self.world.boats if b is not self.boat]
        truths: list[TargetTruth] = []
        order = sorted(others, key=lambda b: -float(np.hypot(*(np.array(
            b.hull.body.position) - pos[:2]))))
        for boat in order:  # far to near: nearer hulls paint over farther ones
            geometry = self._hull_geometry(boat)
            faces = self._visible_faces(geometry, pos, rot)
            if not faces:
                continue  # wholly behind the near plane
            offset = float(self.rng.normal(0, self.image_noise_px)) if self.image_noise_px else 0.0
            for face in faces:
                face.uv[:, 0] += offset
            corners = np.concatenate([face.uv for face in faces])
            x0, y0 = np.floor(corners.min(axis=0)).astype(int)
            x1, y1 = np.ceil(corners.max(axis=0)).astype(int)
            bbox = (max(0, x0), max(0, y0), min(w, x1), min(h, y1))
            if bbox[0] >= bbox[2] or bbox[1] >= bbox[3]:
                continue  # beside the camera or out of the field of view
            self._paint_hull(img, boat.index, faces, offset)
            centre = np.array([[*boat.hull.body.position, boat.hull.spec.freeboard_m / 2]])
            cuv, _cz = self._project(centre, pos, rot)
            rel = np.asarray(boat.hull.body.position) - pos[:2]
            bearing = math.remainder(math.atan2(rel[0], rel[1]) - self.boat.hull.heading_rad,
                                     2 * math.pi)
            truths.append(TargetTruth(boat.index, tuple(int(v) for v in bbox),  # type: ignore[arg-type]
                                      (float(cuv[0, 0]), float(cuv[0, 1])),
                                      float(np.hypot(*rel)), bearing, offset, ()))
        # Occlusion is known only once every nearer hull is drawn: fill it in now.
        result = []
        for t in truths:
            nearer = tuple(o.boat_index for o in truths
                           if o.range_m < t.range_m and _overlap(o.bbox_px, t.bbox_px))
            result.append(TargetTruth(t.boat_index, t.bbox_px, t.centroid_px, t.range_m,
                                      t.bearing_rad, t.injected_error_px, nearer))
        return sorted(result, key=lambda t: t.boat_index)

    def _visible_faces(self, geometry: _HullGeometry, pos: np.ndarray,
                       rot: np.ndarray) -> list[_Face]:
        """The faces that look at the camera, cut at the near plane and projected.

        A face is seen from outside when the camera lies on the side its outward normal
        points to: n · (c − p) > 0 for any point p on it. On a convex hull the faces that
        pass never overlap; they are still painted far to near, in case one is not.
        """
        sides = geometry.sides_enu
        facing = np.einsum("ij,ij->i", geometry.normal_en, pos[:2] - sides[:, 0, :2]) > 0.0
        polys = [(i, poly) for i, poly in zip(np.flatnonzero(facing).tolist(),
                                              (sides[facing] - pos) @ rot.T, strict=True)]
        if pos[2] > geometry.deck_enu[0, 2]:  # the deck, seen only from above it
            polys.append((-1, (geometry.deck_enu - pos) @ rot.T))
        faces = []
        for i, poly in sorted(polys, key=lambda face: -float(face[1][:, 2].mean())):
            front = _clip_near(poly)
            if len(front) < 3:
                continue
            marker = geometry.marker_enu.get(i)
            shade = 0.8 if i < 0 else 0.9 + 0.1 * math.cos(i * 1.3)  # keeps the faces apart
            faces.append(_Face(self._to_pixels(front), shade,
                               None if marker is None else (marker - pos) @ rot.T))
        return faces

    def _to_pixels(self, pc: np.ndarray) -> np.ndarray:
        """Pinhole projection u = cx + fx·x/z, v = cy + fy·y/z of points in front of the camera."""
        return self._principal_px + self._focal_px * (pc[:, :2] / pc[:, 2:3])

    def _paint_hull(self, img: np.ndarray, index: int, faces: list[_Face],
                    offset_px: float) -> None:
        h, w = img.shape[:2]
        for face in faces:
            pts = face.uv.tolist()
            if not _meets_image(pts, w, h):
                continue
            cv2.fillConvexPoly(img, _fixed_point(_inset(pts, _AA_SPREAD_PX)),
                               (ORANGE_BGR * face.shade).tolist(), lineType=cv2.LINE_AA,
                               shift=_SHIFT)
            if face.marker_cam is not None:
                self._paint_marker(img, index, face.marker_cam, offset_px)

    def _paint_marker(self, img: np.ndarray, index: int, corners_cam: np.ndarray,
                      offset_px: float) -> None:
        """Paint the printed marker, seen in perspective, where it sits on a face.

        The marker's plane maps to the image by the homography H = K [e_x  e_y  p_0]
        (as in Zhang's calibration, H = K [r₁ r₂ t]), with e_x, e_y one artwork pixel
        along and down the marker and p_0 its first pixel, all in the camera frame. It
        is exact wherever the plane is in front of the camera; a marker cut by the near
        plane is painted only inside its clipped outline.
        """
        front = _clip_near(corners_cam)
        if len(front) < 3:
            return
        uv = self._to_pixels(front) + np.array([offset_px, 0.0])
        h, w = img.shape[:2]
        x0, y0 = np.floor(uv.min(axis=0)).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 1
        size_px = max(x1 - x0, y1 - y0)
        x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
        if x1 - x0 < 2 or y1 - y0 < 2:
            return
        levels = _marker_pyramid(index)
        level = levels[min(len(levels) - 1, max(0, int(math.log2(max(
            1.0, max(levels[0].shape[:2]) / max(size_px, 1))))))]
        rows, cols = level.shape[:2]
        tl, tr, _br, bl = corners_cam
        e_x, e_y = (tr - tl) / cols, (bl - tl) / rows  # one artwork pixel along and down
        plane = np.stack([e_x, e_y, tl + 0.5 * (e_x + e_y)], axis=1)  # pixel centres at +0.5
        k = np.array([[self.fx, 0.0, self.cx + offset_px - x0],
                      [0.0, self.fy, self.cy - y0], [0.0, 0.0, 1.0]])
        view = img[y0:y1, x0:x1]
        if (corners_cam[:, 2] >= NEAR_M).all():  # all in front: the artwork's edge is the mask
            cv2.warpPerspective(level, k @ plane, (x1 - x0, y1 - y0), dst=view,
                                flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT)
            return
        patch = view.copy()
        cv2.warpPerspective(level, k @ plane, (x1 - x0, y1 - y0), dst=patch,
                            flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT)
        inside = np.zeros(view.shape[:2], np.uint8)
        cv2.fillConvexPoly(inside, _fixed_point((uv - np.array([x0, y0])).tolist()), 255,
                           shift=_SHIFT)
        cv2.copyTo(patch, inside, view)

    def _camera_effects(self, img: np.ndarray) -> np.ndarray:
        sp = self.spec
        blur_px = abs(self.boat.hull.yaw_rate_rad_s) * sp.exposure_s * self.fx
        if blur_px >= 1.5:
            img = cv2.blur(img, (round(blur_px), 1))
        now_s = self.world.time_s
        since_s = 1.0 / sp.rate_hz if self._last_frame_s is None else now_s - self._last_frame_s
        self._last_frame_s = now_s
        gain = max(0.4, 1.0 + self._gain.step(since_s))
        if self._noise_lut is None:
            return cv2.convertScaleAbs(img, alpha=gain)
        # Fresh sensor noise each frame: a uniform byte per pixel through the Gaussian's
        # quantile table, a small fraction of the cost of drawing normals.
        h, w = img.shape[:2]
        words = self.rng.integers(0, 2**64, -(-h * w // 8), dtype=np.uint64)  # 8 bytes a draw
        levels = words.view(np.uint8)[:h * w].reshape(h, w)
        # Into buffers kept from frame to frame: fresh pages cost more than the noise.
        cv2.LUT(levels, self._noise_lut, dst=self._noise_gray)
        noise = cv2.cvtColor(self._noise_gray, cv2.COLOR_GRAY2BGR, dst=self._noise_bgr)
        # img · gain + (noise + 128) − 128, saturating: exposure and sensor noise in one pass
        return cv2.addWeighted(img, gain, noise, 1.0, -128.0)


def _hull_geometry(boat: SimBoat) -> _HullGeometry:
    """A hull as the prism its outline sweeps from the waterline up to the freeboard."""
    body = boat.hull.body
    c, s = math.cos(body.angle), math.sin(body.angle)
    outline = np.asarray(boat.hull.outline)  # body frame: x forward, y to port
    en = outline @ np.array([[c, s], [-s, c]]) + np.array(tuple(body.position))
    x, y = en[:, 0], en[:, 1]
    if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0:
        en = en[::-1]  # anticlockwise seen from above, whichever way the outline runs
    freeboard_m = boat.hull.spec.freeboard_m
    bottom = np.column_stack([en, np.zeros(len(en))])
    top = np.column_stack([en, np.full(len(en), freeboard_m)])
    sides = np.stack([bottom, np.roll(bottom, -1, axis=0), np.roll(top, -1, axis=0), top], axis=1)
    edge = np.roll(en, -1, axis=0) - en
    length_m = np.hypot(edge[:, 0], edge[:, 1])
    along = edge / length_m[:, None]
    normal = np.column_stack([along[:, 1], -along[:, 0]])  # outward for an anticlockwise ring
    up = np.array([0.0, 0.0, 1.0])
    markers = {}
    for i in np.nonzero(length_m >= MARKER_MIN_FACE_M)[0]:
        # Centred on the face, undistorted; seen from outside, its left edge is at vertex i.
        half_h = 0.5 * MARKER_FILL * min(float(length_m[i]) / MARKER_ASPECT, freeboard_m)
        across = MARKER_ASPECT * half_h * np.array([*along[i], 0.0])
        rise = half_h * up
        centre = np.array([*(en[i] + 0.5 * edge[i]), 0.5 * freeboard_m])
        markers[int(i)] = np.stack([centre - across + rise, centre + across + rise,
                                    centre + across - rise, centre - across - rise])
    return _HullGeometry(sides, top, normal, markers)


def _noise_table(sigma: float) -> np.ndarray | None:
    """128 + σ·Φ⁻¹((k + ½)/256) for k = 0…255: equiprobable levels of a Gaussian, rounded.

    Indexed by a uniform byte, it gives noise of standard deviation σ (within 5 % for
    σ ≥ 1: the rounding adds back what the cut at ±2.9 σ takes away) at the cost of one
    table look-up per pixel.
    """
    if sigma <= 0:
        return None
    unit = statistics.NormalDist()
    levels = [128 + sigma * unit.inv_cdf((k + 0.5) / 256) for k in range(256)]
    return np.clip(np.round(levels), 0, 255).astype(np.uint8)


def _clip_near(poly_cam: np.ndarray) -> np.ndarray:
    """The part of a convex polygon at or beyond the near plane z = NEAR_M.

    Sutherland–Hodgman against the one plane: keep the vertices in front, and add the
    crossing point on each edge that passes through the plane.
    """
    inside = poly_cam[:, 2] >= NEAR_M
    if inside.all():
        return poly_cam
    kept = []
    for k in range(len(poly_cam)):
        p, q = poly_cam[k], poly_cam[(k + 1) % len(poly_cam)]
        if inside[k]:
            kept.append(p)
        if inside[k] != inside[(k + 1) % len(poly_cam)]:
            kept.append(p + (NEAR_M - p[2]) / (q[2] - p[2]) * (q - p))
    return np.array(kept).reshape(-1, 3)


Polygon = list[list[float]]
"""A small polygon's vertices as plain lists: quicker than numpy at four or five points."""


def _inset(pts: Polygon, d_px: float) -> Polygon:
    """A convex polygon with every edge moved `d_px` inwards (a mitred offset).

    Vertex k moves by d (n₋ + n₊)/(1 + n₋·n₊), with n₋, n₊ the inward unit normals of
    its two edges. A polygon too small to shrink is returned as it is.
    """
    n = len(pts)
    edges = list(zip(pts, pts[1:] + pts[:1], strict=True))
    turn = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in edges)
    if n < 3 or turn == 0.0:
        return pts
    sign = math.copysign(1.0, turn)
    normals = []
    for (x0, y0), (x1, y1) in edges:
        length = math.hypot(x1 - x0, y1 - y0)
        if length < 1e-6:
            return pts
        normals.append((-(y1 - y0) / length * sign, (x1 - x0) / length * sign))
    shrunk = []
    for k in range(n):
        (ax, ay), (bx, by) = normals[k - 1], normals[k]
        scale = d_px / (1.0 + max(ax * bx + ay * by, -0.8))  # no spikes at sharp corners
        shrunk.append([pts[k][0] + scale * (ax + bx), pts[k][1] + scale * (ay + by)])
    for k, ((x0, y0), (x1, y1)) in enumerate(edges):
        (u0, v0), (u1, v1) = shrunk[k], shrunk[(k + 1) % n]
        if (u1 - u0) * (x1 - x0) + (v1 - v0) * (y1 - y0) <= 0.0:
            return pts  # an edge would turn over: narrower than the inset
    return shrunk


def _fixed_point(pts: Polygon) -> np.ndarray:
    """Pixel coordinates in OpenCV's fixed point, so edges fall where the pinhole puts them."""
    one, limit = 1 << _SHIFT, 1 << 30  # the limit, far beyond any image, keeps int32 whole
    return np.array([[max(-limit, min(limit, round(x * one))),
                      max(-limit, min(limit, round(y * one)))] for x, y in pts], np.int32)


def _meets_image(pts: Polygon, w: int, h: int) -> bool:
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return max(xs) >= 0 and max(ys) >= 0 and min(xs) < w and min(ys) < h


@functools.lru_cache(maxsize=64)
def _marker_pyramid(boat_index: int) -> tuple[np.ndarray, ...]:
    """The printed marker at halving resolutions: what the optics average over a pixel.

    A marker minified more than twofold in one bilinear warp would alias; the warp
    starts instead from the level just larger than the marker's image.
    """
    levels = [marker_image(boat_index)]
    while min(levels[-1].shape[:2]) >= 12:
        levels.append(cv2.pyrDown(levels[-1]))
    return tuple(levels)


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]
