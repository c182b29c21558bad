"""The camera against the pinhole model, and its marker against SIFT."""

from __future__ import annotations

import math

import cv2
import numpy as np

from sim.camera import Camera, CameraSpec
from sim.environment import EnvironmentSpec
from sim.world import World, WorldSpec

LEVEL = CameraSpec(tilt_down_deg=0.0, noise_sigma=0.0)


def scene(target_ne: tuple[float, float], target_heading: float = math.pi / 2,
          spec: CameraSpec = LEVEL, image_noise_px: float = 0.0, seed: int = 1):  # type: ignore[no-untyped-def]
    world = World(WorldSpec(environment=EnvironmentSpec()), seed=seed)
    me = world.add_boat(0.0, 0.0, 0.0)
    world.add_boat(*target_ne, target_heading)
    world.step()
    return world, Camera(world, me, spec, image_noise_px)


def orange_mask(image: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    return cv2.inRange(hsv, (5, 150, 120), (25, 255, 255))


def test_target_pixel_height_falls_with_range_as_the_pinhole_model_says() -> None:
    freeboard = 0.35
    for range_m in (4.0, 8.0, 16.0):
        _, cam = scene((range_m, 0.0))  # broadside, dead ahead
        frame = cam.render()
        rows = np.nonzero(orange_mask(frame.image).any(axis=1))[0]
        height_px = rows.max() - rows.min() + 1
        near_face = range_m - 0.25 - LEVEL.mount_forward_m  # the side facing us
        expected = cam.fy * freeboard / near_face
        assert math.isclose(height_px, expected, rel_tol=0.12, abs_tol=1.5), range_m
        (t,) = frame.targets
        assert math.isclose(t.range_m, range_m - LEVEL.mount_forward_m, rel_tol=0.02)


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


def test_sift_finds_the_target_from_a_reference_view_at_other_ranges() -> None:
    """The paper's detector matches a reference image of the other boat into each frame."""
    sift = cv2.SIFT_create()
    _, cam = scene((3.0, 0.0), spec=CameraSpec(noise_sigma=3.0), seed=1)
    ref_frame = cam.render()
    x0, y0, x1, y1 = ref_frame.targets[0].bbox_px
    ref = cv2.cvtColor(ref_frame.image[y0:y1, x0:x1], cv2.COLOR_BGR2GRAY)
    kp_ref, d_ref = sift.detectAndCompute(ref, None)
    for range_m, east_m in ((4.0, 0.5), (5.0, -0.5), (2.5, 0.2)):
        _, cam = scene((range_m, east_m), spec=CameraSpec(noise_sigma=3.0), seed=2)
        frame = cam.render()
        kp, d = sift.detectAndCompute(cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY), None)
        good = [m for m, n in cv2.BFMatcher().knnMatch(d_ref, d, k=2)
                if m.distance < 0.75 * n.distance]
        assert len(good) >= 12, range_m
        src = np.float32([kp_ref[m.queryIdx].pt for m in good])
        dst = np.float32([kp[m.trainIdx].pt for m in good])
        homography, inliers = cv2.findHomography(src, dst, cv2.RANSAC, 4.0)
        assert int(inliers.sum()) >= 8
        centre = cv2.perspectiveTransform(
            np.float32([[[(x1 - x0) / 2, (y1 - y0) / 2]]]), homography)[0, 0]
        tx0, ty0, tx1, ty1 = frame.targets[0].bbox_px
        assert tx0 <= centre[0] <= tx1 and ty0 <= centre[1] <= ty1


def test_frames_are_deterministic_for_a_seed() -> None:
    _, cam_a = scene((5.0, 1.0), spec=CameraSpec(), seed=9)
    _, cam_b = scene((5.0, 1.0), spec=CameraSpec(), seed=9)
    assert np.array_equal(cam_a.render().image, cam_b.render().image)
