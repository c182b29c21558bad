"""The pipeline's outputs: its age and latency on the sim clock, what a GCS reads as
LANDING_TARGET, and the annotated JPEG asked for with MAV_CMD_IMAGE_START_CAPTURE.

Independent truth: the simulator's projection of the target (its box and centre), the
scripted distance, the worker's configured latency, and the pinhole model worked by hand
(f = 320 / tan 35° for 640 px across 70°).
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from autopilot_bridge.dialect import mavlink as M
from tests.unit.vehicle_harness import VehicleHarness, of_type
from tests.vision.scenes import on_target, scene, still

F_PX = 320 / math.tan(math.radians(35))
EAST = math.pi / 2


def command(cmd: int, *p: float) -> object:
    p7 = list(p) + [0.0] * (7 - len(p))
    return M.MAVLink_command_long_message(1, 1, cmd, 0, *p7)


def test_detection_arrives_one_latency_after_its_frame_and_says_how_old_it_is() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(3.5, 0.8, EAST)}, latency_s=1.0)
    while s.pipeline.detection is None:
        s.runner.step()
    released_s = s.world.time_s
    _, capture_s = s.pipeline.detection
    # Released 1 s (the paper's detection time) after the frame it was run on ...
    assert math.isclose(released_s - capture_s, 1.0, abs_tol=0.011)
    # ... and handed to the tracker, which caught up on the newest frame at once: what the
    # controller reads is under one frame period old, and on the target.
    report = s.pipeline.report
    assert report.found and report.age_s(released_s) < 0.1 + 1e-9
    assert report.capture_s > capture_s + 0.9
    s.run(1.0)
    last = s.samples[-1]
    assert last.report.found and last.report.source == "tracker"
    assert last.report.age_s(last.time_s) < 0.1 + 1e-9
    assert on_target(last.report, last.truths[1])


def test_papers_timing_detections_after_1_s_and_tracks_after_100_ms() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(3.5, -0.6, EAST)}, latency_s=1.0,
              track_latency_s=0.1)
    s.run(3.0)
    tracked = [x for x in s.samples if x.time_s > 2.0]
    assert all(x.report.found and x.report.source == "tracker" for x in tracked)
    ages = [x.report.age_s(x.time_s) for x in tracked]
    # held 0.1 s after their frame, and replaced by the next a frame period later
    assert min(ages) >= 0.1 - 1e-9 and max(ages) <= 0.2 + 1e-9


def test_gcs_reads_landing_target_at_the_true_bearing_and_range(tmp_path: Path) -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(4.0, 1.0, EAST)})
    s.pipeline.snapshot_dir = tmp_path
    s.run(2.0)
    truth = s.samples[-1].truths[1]
    with VehicleHarness() as h:
        h.autopilot.vision = s.pipeline
        out = h.deliver(command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_LANDING_TARGET))
        (msg,) = of_type(out, "LANDING_TARGET")
    true_angle_x = math.atan((truth.centroid_px[0] - 320) / F_PX)
    assert abs(msg.angle_x - true_angle_x) < math.radians(1.5)
    assert abs(msg.distance - truth.range_m) / truth.range_m < 0.12
    x0, _, x1, _ = truth.bbox_px
    true_size_x = math.atan((x1 - 320) / F_PX) - math.atan((x0 - 320) / F_PX)
    assert abs(msg.size_x - true_size_x) / true_size_x < 0.1
    assert msg.time_usec == round(s.pipeline.report.capture_s * 1e6)
    assert msg.frame == M.MAV_FRAME_BODY_FRD


def test_image_capture_command_writes_the_frame_with_white_and_red_boxes(
        tmp_path: Path) -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(3.0, -0.5, EAST)})
    s.pipeline.snapshot_dir = tmp_path
    s.run(2.0)
    with VehicleHarness() as h:
        h.autopilot.vision = s.pipeline
        out = h.deliver(command(M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1))
        (ack,) = of_type(out, "COMMAND_ACK")
        assert ack.result == M.MAV_RESULT_ACCEPTED
    s.run(0.2)
    (path,) = s.pipeline.snapshots
    image = cv2.imread(str(path))
    assert image is not None and image.shape == (480, 640, 3)
    found, _ = s.pipeline.detection  # type: ignore[misc]
    tx0, ty0, _, ty1 = s.pipeline.report.box_px  # type: ignore[misc]
    # JPEG blurs colours a little: white is bright in every channel, red in red only.
    (qx0, qy0), (qx1, qy1) = np.round(found.quad_px[:2]).astype(int)  # its top edge
    us = np.arange(qx0 + 4, qx1 - 4)
    vs = np.round(qy0 + (us - qx0) * (qy1 - qy0) / (qx1 - qx0)).astype(int)
    top_edge = image[vs, us].astype(int)
    assert (top_edge.min(axis=1) > 200).mean() > 0.8
    left_edge = image[ty0 + 3:ty1 - 3, tx0].astype(int)
    red = (left_edge[:, 2] > 180) & (left_edge[:, 0] < 90) & (left_edge[:, 1] < 90)
    assert red.mean() > 0.8


def test_image_capture_without_a_camera_is_refused() -> None:
    with VehicleHarness() as h:
        out = h.deliver(command(M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1))
        (ack,) = of_type(out, "COMMAND_ACK")
        assert ack.result == M.MAV_RESULT_UNSUPPORTED
        out = h.deliver(command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_LANDING_TARGET))
        assert not of_type(out, "LANDING_TARGET")


def test_no_landing_target_while_the_target_is_not_seen() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(-4.0, 0.0, EAST)})  # behind us
    s.run(1.5)
    assert not s.pipeline.report.found
    with VehicleHarness() as h:
        h.autopilot.vision = s.pipeline
        out = h.deliver(command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_LANDING_TARGET))
        assert not of_type(out, "LANDING_TARGET")
    assert np.isfinite(s.world.time_s)
