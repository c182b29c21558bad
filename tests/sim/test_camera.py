"""The camera against a pinhole model worked by hand, and against the printed marker.

Independent truth here is the hull's data sheet (1.0 × 0.5 m, 0.35 m freeboard), the
camera's mount (0.5 m forward, 0.3 m up, level), the ranges we place the target at, and
the flat marker artwork a real boat would carry (`marker_image`), never a render.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from companion import camera as camera_params
from companion.camera import CameraConfig
from params import ParamStore
from sim.camera import Camera, CameraSpec, marker_image
from sim.environment import EnvironmentSpec
from sim.world import World, WorldSpec

LEVEL = CameraSpec(tilt_down_deg=0.0, noise_sigma=0.0)
LENGTH_M, BEAM_M, FREEBOARD_M = 1.0, 0.5, 0.35
SIDE_MIDDLE_AFT_M = 0.1  # the straight side runs from the transom to 0.3 m forward of centre
MOUNT_FORWARD_M, MOUNT_HEIGHT_M = 0.5, 0.3
FOCAL_PX = 320 / math.tan(math.radians(35))  # 640 px across a 70° field of view
CX_PX, CY_PX = 320.0, 240.0
VIEWS = {  # target heading (we look north), how far its near end is from its centre, and
    # where the middle of the face towards us is, to our right of the hull's centre
    "bow-on": (math.pi, LENGTH_M / 2, 0.0),
    "stern-on": (0.0, LENGTH_M / 2, 0.0),
    "broadside": (math.pi / 2, BEAM_M / 2, -SIDE_MIDDLE_AFT_M),  # bow to our right
    "broadside, port": (3 * math.pi / 2, BEAM_M / 2, SIDE_MIDDLE_AFT_M),  # bow to our left
}


def scene(target_ne: tuple[float, float], target_heading: float = math.pi / 2,
          spec: CameraSpec = LEVEL, image_noise_px: float = 0.0, seed: int = 1):  # type: ignore[no-untyped-def]
    world = World(WorldSpec(environment=EnvironmentSpec()), seed=seed)
    me = world.add_boat(0.0, 0.0, 0.0)
    world.add_boat(*target_ne, target_heading)
    world.step()
    return world, Camera(world, me, spec, image_noise_px)


def view(name: str, near_m: float, east_m: float = 0.0, spec: CameraSpec = LEVEL,
         seed: int = 1) -> tuple[Camera, Camera]:
    """The target dead ahead with its near face `near_m` from the lens, and the same
    scene with the target out of sight behind us: the background it is painted on."""
    heading, half_m, _ = VIEWS[name]
    _, cam = scene((MOUNT_FORWARD_M + near_m + half_m, east_m), heading, spec, seed=seed)
    _, empty = scene((-50.0, 0.0), heading, spec, seed=seed)
    return cam, empty


def orange_mask(image: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    return cv2.inRange(hsv, (5, 150, 120), (25, 255, 255))


def silhouette(cam: Camera, empty: Camera) -> np.ndarray:
    """Where the frame leaves the background: pixels the target covers a third of or more."""
    diff = np.abs(cam.render().image.astype(int) - empty.render().image.astype(int))
    return diff.max(axis=2) > 40


@pytest.mark.parametrize("name", VIEWS)
@pytest.mark.parametrize("near_m", [1.0, 2.0, 4.0, 8.0])
def test_hull_spans_the_rows_the_pinhole_model_gives(name: str, near_m: float) -> None:
    """Top edge at v = cy − f (H − h)/Z, near waterline at v = cy + f h/Z: f·H/Z rows."""
    cam, empty = view(name, near_m)
    rows = np.nonzero(silhouette(cam, empty).any(axis=1))[0]
    top_px = CY_PX - FOCAL_PX * (FREEBOARD_M - MOUNT_HEIGHT_M) / near_m
    waterline_px = CY_PX + FOCAL_PX * MOUNT_HEIGHT_M / near_m
    assert abs((rows.max() + 1 - rows.min()) - FOCAL_PX * FREEBOARD_M / near_m) <= 2.0
    assert abs(rows.min() - top_px) <= 1.5
    assert abs(rows.max() + 1 - waterline_px) <= 1.5  # the band down to the near waterline


@pytest.mark.parametrize("name", ["stern-on", "broadside", "broadside, port"])
@pytest.mark.parametrize("near_m", [1.0, 2.0, 4.0])
def test_sift_finds_the_printed_marker_the_right_way_round(name: str, near_m: float) -> None:
    """The paper's detector: SIFT matches of the flat artwork, and a homography.

    The homography must put the artwork's centre where the pinhole puts the centre of
    the face towards us, and keep its corners in the same turn: a mirrored marker, or
    the far side's, fails.
    """
    cam, _ = view(name, near_m, spec=CameraSpec(tilt_down_deg=0.0), seed=3)
    printed = cv2.cvtColor(marker_image(1), cv2.COLOR_BGR2GRAY)
    frame = cv2.cvtColor(cam.render().image, cv2.COLOR_BGR2GRAY)
    sift = cv2.SIFT_create()
    kp_ref, d_ref = sift.detectAndCompute(printed, None)
    kp, d = sift.detectAndCompute(frame, None)
    good = [m for m, n in cv2.BFMatcher().knnMatch(d_ref, d, k=2)
            if m.distance < 0.75 * n.distance]
    src = np.float32([kp_ref[m.queryIdx].pt for m in good])
    dst = np.float32([kp[m.trainIdx].pt for m in good])
    homography, inliers = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
    assert homography is not None and int(inliers.sum()) >= 10
    h, w = printed.shape
    corners = np.float32([[[0, 0]], [[w, 0]], [[w, h]], [[0, h]]])
    seen = cv2.perspectiveTransform(corners, homography)[:, 0]
    centre = cv2.perspectiveTransform(np.float32([[[w / 2, h / 2]]]), homography)[0, 0]
    face_centre = (CX_PX + FOCAL_PX * VIEWS[name][2] / near_m,
                   CY_PX + FOCAL_PX * (MOUNT_HEIGHT_M - FREEBOARD_M / 2) / near_m)
    assert math.dist(centre, face_centre) <= 2.0 + 4.0 / near_m
    assert signed_area(seen) > 0 and signed_area(corners[:, 0]) > 0


def signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_the_target_is_still_drawn_five_centimetres_away() -> None:
    """Docking: the lens 5 cm from the hull. Broadside, opposite a plain stretch of the
    side 0.4 m aft of the hull's centre, past the marker, the whole view is orange."""
    cam, _ = view("broadside", 0.05, east_m=0.4)
    frame = cam.render()
    assert np.count_nonzero(orange_mask(frame.image)) >= 0.99 * frame.image.shape[0] * 640
    assert [t.bbox_px for t in frame.targets] == [(0, 0, 640, 480)]


@pytest.mark.parametrize("name", VIEWS)
def test_every_view_fills_the_frame_at_five_centimetres(name: str) -> None:
    cam, empty = view(name, 0.05)
    assert silhouette(cam, empty).mean() >= 0.9


def test_target_centroid_lies_at_the_true_bearing() -> None:
    for bearing_deg in (-20.0, 0.0, 15.0):
        b = math.radians(bearing_deg)
        # Pointing away along the line of sight: we see its stern square on.
        cam_north = LEVEL.mount_forward_m
        _, cam = scene((cam_north + 6.0 * math.cos(b), 6.0 * math.sin(b)), target_heading=b)
        frame = cam.render()
        cols = np.nonzero(orange_mask(frame.image))[1]
        (t,) = frame.targets
        expected_u = cam.cx + cam.fx * math.tan(t.bearing_rad)
        assert math.isclose(cols.mean(), expected_u, abs_tol=4.0)
        assert math.isclose(t.centroid_px[0], expected_u, abs_tol=2.0)
        assert t.bbox_px[0] <= cols.min() and cols.max() < t.bbox_px[2] + 1


def test_a_target_behind_the_camera_is_not_drawn() -> None:
    _, cam = scene((-6.0, 0.0))
    frame = cam.render()
    assert frame.targets == [] and not orange_mask(frame.image).any()


def test_injected_image_error_has_the_configured_sigma() -> None:
    _, cam = scene((6.0, 0.0), image_noise_px=20.0)
    offsets = [cam.render().targets[0].injected_error_px for _ in range(300)]
    assert math.isclose(float(np.std(offsets)), 20.0, rel_tol=0.15)


def test_frames_are_deterministic_for_a_seed() -> None:
    _, cam_a = scene((5.0, 1.0), spec=CameraSpec(), seed=9)
    _, cam_b = scene((5.0, 1.0), spec=CameraSpec(), seed=9)
    for _ in range(3):
        assert np.array_equal(cam_a.render().image, cam_b.render().image)


def test_sensor_noise_is_fresh_in_every_frame() -> None:
    """Twelve frames of a still sky: the noise (what a 3 px blur removes) is new each
    time, uncorrelated frame to frame, with the configured sigma."""
    _, cam = scene((-50.0, 0.0), spec=CameraSpec(tilt_down_deg=0.0, noise_sigma=3.0))
    residuals = []
    for _ in range(12):
        sky = cam.render().image[:150, :, 1].astype(np.float32)  # green: never saturated
        residuals.append((sky - cv2.GaussianBlur(sky, (0, 0), 3.0)).ravel())
    for i, a in enumerate(residuals):
        assert 2.4 <= float(np.std(a)) <= 3.3
        for b in residuals[i + 1:]:
            assert abs(float(np.corrcoef(a, b)[0, 1])) < 0.05


@pytest.mark.parametrize("rate_hz", [10.0, 30.0, 7.0, 12.5])
def test_frames_come_at_the_rate_cam_rate_asks_for(rate_hz: float) -> None:
    """Frame k on the first step at or after k / CAM_RATE on the sim clock: exactly
    10·CAM_RATE frames in 10 s, each at most one step late."""
    params = ParamStore(camera_params.PARAMS)
    params.set("CAM_RATE", rate_hz)
    world = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    cam = Camera(world, world.add_boat(0.0, 0.0, 0.0),
                 CameraSpec(rate_hz=CameraConfig.from_params(params).rate_hz))
    times = []
    for _ in range(1000):
        world.step()
        if cam.due():
            times.append(world.time_s)
    assert len(times) == math.floor(10.0 * rate_hz)
    dt_s = world.spec.dt_s
    for k, t in enumerate(times, start=1):
        assert k / rate_hz - 1e-9 <= t < k / rate_hz + dt_s - 1e-9


@pytest.mark.parametrize("bad", [dict(rate_hz=0.0), dict(rate_hz=-5.0), dict(hfov_deg=180.0),
                                 dict(width_px=0), dict(noise_sigma=-1.0)])
def test_a_bad_camera_spec_is_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        CameraSpec(**bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(("tilt_down_deg", "looks_at"), [(30.0, "water"), (-30.0, "sky")])
@pytest.mark.parametrize("hfov_deg", [20.0, 60.0])
def test_a_steep_tilt_that_puts_the_horizon_out_of_frame_shows_only_water_or_sky(
        tilt_down_deg: float, looks_at: str, hfov_deg: float) -> None:
    """CAM_TILT allows ±30°: with a narrow lens the horizon leaves the frame entirely.

    The sky is smooth along every row; the water carries ripples: so a frame of only water
    has texture along its top row, a frame of only sky along none of its rows.
    """
    world = World(seed=1)
    me = world.add_boat(0.0, 0.0, 0.0)
    world.step()
    steep = Camera(world, me, CameraSpec(width_px=160, height_px=120, hfov_deg=hfov_deg,
                                         tilt_down_deg=tilt_down_deg, noise_sigma=0.0))
    image = steep.render().image.astype(float)
    assert image.shape == (120, 160, 3)
    texture = [float(image[row].std(axis=0).mean()) for row in (0, 60, 119)]
    if looks_at == "water":
        assert min(texture) > 1.0, texture
    else:
        assert max(texture) < 0.5, texture
