"""A forward camera on a simulated boat that renders what it sees, with ground truth.

Pinhole model (OpenCV convention: x right, y down, z forward), mounted at the bow,
moved by the boat's heading, roll and pitch. Each frame is a real BGR image: sky
above the horizon, textured water with sun glare below it, and every other boat as
a salient orange hull carrying a high-contrast marker that SIFT can match, drawn far
to near so nearer hulls occlude farther ones. Then motion blur from the yaw rate,
a slowly drifting exposure, and sensor noise. Ground truth (bounding box, range,
bearing, centroid) comes with every frame.

Rendering lives here, outside the world: the physics never imports it, and a world
renders only when a camera's frame is due.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass, field

import cv2
import numpy as np

from sim.environment import GaussMarkov
from sim.world import SimBoat, World

ORANGE_BGR = np.array([0, 110, 255], dtype=np.float32)
_HULL_CACHE: weakref.WeakKeyDictionary[World, tuple[int, dict[int, np.ndarray]]] = (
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


@functools.lru_cache(maxsize=256)
def marker_image(boat_index: int, size_px: int = 96) -> np.ndarray:
    """A boat's marker: seeded high-contrast blobs at two scales in a black frame.

    Blobs at several scales give SIFT many distinctive keypoints at any range; a
    regular grid of cells would repeat itself and defeat the matcher's ratio test.
    """
    rng = np.random.default_rng(1000 + boat_index)
    coarse = cv2.resize(rng.random((5, 5)).astype(np.float32), (size_px, size_px),
                        interpolation=cv2.INTER_CUBIC)
    fine = cv2.resize(rng.random((10, 10)).astype(np.float32), (size_px, size_px),
                      interpolation=cv2.INTER_CUBIC)
    tex = 0.6 * coarse + 0.4 * fine
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    img = (np.clip((tex - 0.5) * 2.2 + 0.5, 0, 1) * 255).astype(np.uint8)
    border = max(2, size_px // 16)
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
        self._noise_bank = [
            cv2.merge([np.clip(self.rng.normal(128, spec.noise_sigma, (h, w)), 0, 255)
                       .astype(np.uint8)] * 3) for _ in range(4)]
        self._build_panorama()

    def due(self) -> bool:
        return self.world.fires(self.spec.rate_hz)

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
        top = self._horizon_row - v_h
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

    def _hull_points(self, boat: SimBoat) -> np.ndarray:
        """The hull's outline at the waterline and at the freeboard, in (east, north, up).

        Shared by every camera in the world for the current step.
        """
        step, cache = _HULL_CACHE.get(self.world, (-1, {}))
        if step != self.world.step_count:
            cache = {}
            _HULL_CACHE[self.world] = (self.world.step_count, cache)
        pts = cache.get(boat.index)
        if pts is None:
            body = boat.hull.body
            c, s = math.cos(body.angle), math.sin(body.angle)
            outline = np.asarray(boat.hull.outline)  # body frame: x forward, y to port
            en = outline @ np.array([[c, s], [-s, c]]) + np.array(tuple(body.position))
            n = len(outline)
            pts = np.empty((2 * n, 3))
            pts[:n, :2] = pts[n:, :2] = en
            pts[:n, 2] = 0.0
            pts[n:, 2] = boat.hull.spec.freeboard_m
            cache[boat.index] = pts
        return pts

    def _draw_boats(self, img: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> list[TargetTruth]:
        h, w = img.shape[:2]
        others = [b for b in self.world.boats if b is not self.boat]
        truths: list[TargetTruth] = []
        order = sorted(others, key=lambda b: -float(np.hypot(*(np.array(
            b.hull.body.position) - pos[:2]))))
        for boat in order:  # far to near: nearer hulls paint over farther ones
            pts = self._hull_points(boat)
            uv, z = self._project(pts, pos, rot)
            if np.any(z < 0.2):
                continue  # behind or beside the camera
            centre = np.array([[*boat.hull.body.position, boat.hull.spec.freeboard_m / 2]])
            cuv, _cz = self._project(centre, pos, rot)
            offset = float(self.rng.normal(0, self.image_noise_px)) if self.image_noise_px else 0.0
            uv = uv + np.array([offset, 0.0])
            x0, y0 = np.floor(uv.min(axis=0)).astype(int)
            x1, y1 = np.ceil(uv.max(axis=0)).astype(int)
            bbox = (max(0, x0), max(0, y0), min(w, x1), min(h, y1))
            if bbox[0] >= bbox[2] or bbox[1] >= bbox[3]:
                continue
            self._paint_hull(img, boat, uv)
            rel = pts.mean(axis=0)[:2] - pos[:2]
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

    def _paint_hull(self, img: np.ndarray, boat: SimBoat, uv: np.ndarray) -> None:
        n = len(boat.hull.outline)
        bottom, top = uv[:n], uv[n:]
        faces = []
        for i in range(n):
            j = (i + 1) % n
            quad = np.array([bottom[i], bottom[j], top[j], top[i]])
            # Screen-space winding tells which sides face the camera.
            area = _signed_area(quad)
            faces.append((area, i, quad))
        for area, i, quad in faces:
            if area <= 0:
                continue
            shade = 0.9 + 0.1 * math.cos(i * 1.3)  # a little shading keeps the faces apart
            cv2.fillConvexPoly(img, np.round(quad).astype(np.int32),
                               (ORANGE_BGR * shade).tolist(), lineType=cv2.LINE_AA)
            (a0, a1), (c0, c1) = boat.hull.outline[i], boat.hull.outline[(i + 1) % n]
            self._paint_marker(img, boat.index, quad, math.hypot(c0 - a0, c1 - a1),
                               boat.hull.spec.freeboard_m)
        cv2.fillConvexPoly(img, np.round(top).astype(np.int32), (ORANGE_BGR * 0.8).tolist(),
                           lineType=cv2.LINE_AA)

    def _paint_marker(self, img: np.ndarray, index: int, quad: np.ndarray, width_m: float,
                      height_m: float) -> None:
        """Warp the boat's square marker onto the middle of a visible side."""
        b0, b1, t1, t0 = quad
        if width_m < 0.45 or float(np.linalg.norm(b1 - b0)) < 12:
            return  # the sides and the transom carry a marker; the short bow faces do not
        side_m = 0.85 * min(width_m, height_m)  # square on the hull, so SIFT sees no stretch
        s0, s1 = 0.5 - side_m / (2 * width_m), 0.5 + side_m / (2 * width_m)
        t0_, t1_ = 0.5 - side_m / (2 * height_m), 0.5 + side_m / (2 * height_m)
        inset = []
        for s, t in ((s0, t0_), (s1, t0_), (s1, t1_), (s0, t1_)):
            bottom = b0 + (b1 - b0) * s
            top = t0 + (t1 - t0) * s
            inset.append(bottom + (top - bottom) * t)
        dst = np.array(inset, np.float32)
        x0, y0 = np.floor(dst.min(axis=0)).astype(int)
        x1, y1 = np.ceil(dst.max(axis=0)).astype(int) + 1
        h, w = img.shape[:2]
        x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
        if x1 - x0 < 4 or y1 - y0 < 4:
            return
        marker = marker_image(index)
        m = marker.shape[0]
        src = np.array([[0, m], [m, m], [m, 0], [0, 0]], np.float32)
        warp = cv2.getPerspectiveTransform(src, dst - np.array([x0, y0], np.float32))
        roi = (x1 - x0, y1 - y0)
        patch = cv2.warpPerspective(marker, warp, roi).astype(np.float32)
        mask = cv2.warpPerspective(np.full((m, m), 1.0, np.float32), warp, roi)[..., None]
        view = img[y0:y1, x0:x1]
        view[:] = (view * (1 - mask) + patch * mask).astype(np.uint8)

    def _camera_effects(self, img: np.ndarray) -> np.ndarray:
        sp = self.spec
        blur_px = abs(self.boat.hull.yaw_rate_rad_s) * sp.exposure_s * self.fx
        if blur_px >= 1.5:
            img = cv2.blur(img, (round(blur_px), 1))
        gain = max(0.4, 1.0 + self._gain.step(1.0 / sp.rate_hz))
        noise = self._noise_bank[int(self.rng.integers(len(self._noise_bank)))]
        # img · gain + (noise + 128) − 128, saturating: exposure and sensor noise in one pass
        return cv2.addWeighted(img, gain, noise, 1.0, -128.0)


def _signed_area(poly: np.ndarray) -> float:
    """Shoelace formula; positive when the vertices run clockwise on screen (y down)."""
    pts = poly.tolist()
    area = 0.0
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
        area += x0 * y1 - x1 * y0
    return 0.5 * area


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]
