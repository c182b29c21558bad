"""Switch A's search order after a loss: a window around the last position, then the frame.

Frames are rendered: one with the target 3 m ahead (the detector starts the track), one
with it gone (out of sight behind us), which the tracker must call lost.
"""

from __future__ import annotations

import math

from companion.vision.detector import FastSiftDetector
from companion.vision.hull import overlaps
from companion.vision.reference import ReferenceImage
from companion.vision.switch import WINDOW_TRIES, State, SwitchA
from sim.camera import marker_image
from sim.vision_cli import staged_frame


def test_redetection_looks_near_the_last_box_first_then_everywhere() -> None:
    seen = staged_frame(3.0, math.radians(-12), math.pi / 2, "calm", seed=2)
    gone = staged_frame(3.0, math.pi, math.pi / 2, "calm", seed=2)  # behind us
    assert seen.truth is not None and gone.truth is None
    switch = SwitchA()
    assert switch.search(seen.frame.image.shape).window_px is None  # nothing known yet
    found = FastSiftDetector(ReferenceImage.from_array(marker_image(1), "boat 1")).detect(
        seen.frame.image)
    assert found is not None
    switch.on_detection(found, seen.frame.image)
    assert switch.state is State.TRACK
    result = switch.on_frame(gone.frame.image)
    assert result is not None and result.lost and switch.state is State.DETECT
    for _ in range(WINDOW_TRIES):
        search = switch.search(gone.frame.image.shape)
        assert search.window_px is not None and overlaps(search.window_px, seen.truth.bbox_px)
        x0, y0, x1, y1 = search.window_px
        assert (x1 - x0) * (y1 - y0) < 0.5 * 640 * 480  # a window, not the frame
        switch.on_detection(None, gone.frame.image)
    assert switch.search(gone.frame.image.shape).window_px is None  # now the whole frame
