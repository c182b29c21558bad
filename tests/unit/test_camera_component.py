"""The camera component on a signing boat, and its commands, over a real loopback link.

Frames from component 100 carry the boat's signature like the autopilot's (a GCS that
requires signing would drop them otherwise), and the ACKs come from the camera.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from autopilot_bridge.camera_component import CAMERA_COMPONENT_ID, CameraComponent
from autopilot_bridge.dialect import mavlink as M
from companion.video_stream import VideoStreamServer, pipeline_view, snapshot_lookup
from tests.unit.test_signing import KEY, required
from tests.unit.vehicle_harness import GCS, of_type
from tests.vision.scenes import scene, still


def camera_on(h, tmp_path: Path) -> CameraComponent:  # type: ignore[no-untyped-def]
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(3.0, 0.3, 0.0)})
    s.pipeline.snapshot_dir = tmp_path / "vision"
    s.run(1.0)
    h.autopilot.vision = s.pipeline
    server = VideoStreamServer(pipeline_view(s.pipeline, lambda: "-"),
                               snapshot_lookup(s.pipeline))
    v = h.vehicle
    v.camera = CameraComponent(h.autopilot, s.pipeline, server, v.router, v.signing,
                               v.system_id, v.clock, lambda: None, lambda: None)
    return v.camera


def signed_gcs_frame(h, msg: object) -> object:  # type: ignore[no-untyped-def]
    mav = M.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    mav.signing.secret_key = KEY
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = h.vehicle.signing.timestamp + 1000
    return M.MAVLink(None).parse_char(msg.pack(mav))  # type: ignore[attr-defined]


def test_camera_frames_are_signed_and_answer_as_component_100(tmp_path: Path) -> None:
    with required(tmp_path) as h:
        camera = camera_on(h, tmp_path)
        try:
            h.clock.advance(1.0)
            h.vehicle.update()  # the camera's heartbeat
            request = M.MAVLink_command_long_message(
                1, CAMERA_COMPONENT_ID, M.MAV_CMD_REQUEST_MESSAGE, 0,
                M.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION, 1, 0, 0, 0, 0, 0)
            h.vehicle.handle(signed_gcs_frame(h, request), 0)
            frames = []
            while True:
                try:
                    frames.append(h.sock.recv(65536))
                except BlockingIOError:
                    break
            keyed = M.MAVLink(None)
            keyed.signing.secret_key = KEY
            msgs = []
            for frame in frames:
                assert frame[2] & M.MAVLINK_IFLAG_SIGNED
                assert hashlib.sha256(KEY + frame[:-6]).digest()[:6] == frame[-6:]
                msgs.append(keyed.parse_char(frame))
            from_camera = [m for m in msgs if m.get_srcComponent() == CAMERA_COMPONENT_ID]
            kinds = [m.get_type() for m in from_camera]
            assert "HEARTBEAT" in kinds and "VIDEO_STREAM_INFORMATION" in kinds
            (ack,) = of_type(from_camera, "COMMAND_ACK")
            assert ack.result == M.MAV_RESULT_ACCEPTED
            (info,) = of_type(from_camera, "VIDEO_STREAM_INFORMATION")
            assert info.uri == camera.server.stream_url
            assert not [m for m in msgs if m.get_type() == "COMMAND_ACK"
                        and m.get_srcComponent() != CAMERA_COMPONENT_ID]  # one ACK only
        finally:
            camera.server.close()


def test_a_capture_with_nowhere_to_keep_it_is_unsupported_and_a_sequence_denied(
        tmp_path: Path) -> None:
    from tests.unit.vehicle_harness import VehicleHarness

    with VehicleHarness() as h:
        camera = camera_on(h, tmp_path)
        try:
            def capture(total: int) -> int:
                out = h.deliver(M.MAVLink_command_long_message(
                    1, CAMERA_COMPONENT_ID, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 0, total,
                    0, 0, 0, 0))
                (ack,) = of_type(out, "COMMAND_ACK")
                assert ack.get_srcComponent() == CAMERA_COMPONENT_ID
                return int(ack.result)

            assert capture(3) == M.MAV_RESULT_DENIED
            camera.vision.snapshot_dir = None
            assert capture(1) == M.MAV_RESULT_UNSUPPORTED
        finally:
            camera.server.close()
