"""A boat's camera view on the page: `corral sim --vision` (2 boats), the station asking
boat 1 for captures over MAVLink (MAV_CMD_IMAGE_START_CAPTURE), and the pictures the
vehicle wrote reaching the page as WebSocket frames. What the browser shows is compared
with the vehicle's own JPEG file, decoded by OpenCV."""

from __future__ import annotations

import base64

import pytest

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

import cv2
import numpy as np

from tests.sitl.sim_process import SimProcess, free_udp_port
from tests.web.harness import TOKEN, ServeProcess


def test_the_camera_view_shows_the_vehicles_own_pictures(browser, artefacts, tmp_path) -> None:  # type: ignore[no-untyped-def]
    port = free_udp_port()
    state_dir = tmp_path / "state"
    sim = SimProcess(state_dir, port, boats=2, speedup=1.0)
    sim.args.append("--vision")
    sim.start()
    serve = ServeProcess(port, artefacts / "serve-camera", "--frames-dir", str(state_dir))
    try:
        serve.start()
        page = browser.new_page(viewport={"width": 1400, "height": 860}, bypass_csp=True)
        page.goto(serve.url + f"#token={TOKEN}")
        page.wait_for_function("window.corral.authed && document.querySelectorAll("
                               "'#boats tbody tr').length === 2", timeout=30000)
        page.locator("#boats tbody tr[data-sid='1'] button.cam").click()
        page.wait_for_function("+(document.querySelector(\".camera[data-sid='1']\")"
                               "?.dataset.frames || 0) >= 3", timeout=30000)
        assert page.evaluate("window.corral.state.cameras['1'].answer") == "ACCEPTED"
        url = page.evaluate("document.querySelector(\".camera[data-sid='1'] canvas\")"
                            ".toDataURL('image/png')")
        page.screenshot(path=str(artefacts / "09-camera.png"))
        page.locator("#boats tbody tr[data-sid='1'] button.cam").click()  # closes the view
        page.close()
    finally:
        serve.stop()
        sim.stop()
    shown = cv2.imdecode(np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8),
                         cv2.IMREAD_COLOR)
    files = sorted((state_dir / "boat-1" / "vision").glob("vision-*.jpg"))
    assert len(files) >= 3
    diffs = []
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if img.shape == shown.shape:
            diffs.append(float(np.abs(img.astype(int) - shown.astype(int)).mean()))
    # one of the vehicle's pictures is the one shown (two JPEG decoders: within a level
    # or two), and the view is not one constant picture (frames differ from each other)
    assert diffs and min(diffs) < 2.0, diffs
    assert max(diffs) > min(diffs)
