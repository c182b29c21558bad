"""The camera looks for the dock's partner: `VisionPipeline.aim` by system id.

Two boats side by side 4 m ahead of ours, each painted with its own marker; truth is
the simulator's projection of each hull in each frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import pytest

from companion.clock import SimClock
from companion.frames import CameraError
from companion.service import check_config
from companion.vision.detector import FastSiftDetector
from companion.vision.pipeline import open_vision
from companion.vision.reference import ReferenceError, ReferenceImage
from companion.vision.targets import TargetMarkers
from sim.camera import marker_image
from tests.vision.scenes import CAMERA, on_target, scene, still

EAST = math.pi / 2


def markers(boats: int) -> TargetMarkers:
    """System id N is boat index N - 1, as in `corral sim`."""
    def reference(system_id: int) -> ReferenceImage | None:
        if not 1 <= system_id <= boats:
            return None
        return ReferenceImage.from_array(marker_image(system_id - 1), f"boat {system_id}")
    return TargetMarkers(reference, FastSiftDetector)


def test_aiming_at_another_boat_moves_the_report_onto_that_boat() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(4.0, -1.3, EAST), 2: still(4.0, 1.3, EAST)},
              target=1)
    s.pipeline.targets = markers(3)
    s.pipeline.aimed_at = 2
    s.run(2.5)
    last = s.samples[-1]
    assert last.report.found and on_target(last.report, last.truths.get(1), slack=0.1)
    assert s.pipeline.aim(3)
    assert not s.pipeline.report.found  # the old boat's track is dropped at once
    s.run(2.5)
    last = s.samples[-1]
    assert last.report.found
    assert on_target(last.report, last.truths.get(2), slack=0.1)
    assert not on_target(last.report, last.truths.get(1), slack=0.1)


def test_aiming_at_a_boat_with_no_reference_keeps_looking_for_the_last() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(4.0, 0.0, EAST)}, target=1)
    s.pipeline.targets = markers(2)
    s.pipeline.aimed_at = 2
    detector = s.pipeline.detector
    assert not s.pipeline.aim(9)
    assert s.pipeline.detector is detector and s.pipeline.aimed_at == 2
    assert s.pipeline.aim(2) and s.pipeline.detector is detector  # already: nothing reset


def test_a_folder_of_sysid_pngs_gives_each_partner_its_photo(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "3.png"), marker_image(2))
    book = TargetMarkers.folder(tmp_path, FastSiftDetector)
    assert book.detector(3) is not None and book.detector(3) is book.detector(3)
    assert book.detector(4) is None
    with pytest.raises(ReferenceError, match="no such folder"):
        TargetMarkers.folder(tmp_path / "missing", FastSiftDetector)


def test_a_boat_config_names_a_folder_of_references(tmp_path: Path) -> None:
    check_config({"camera": {"device": "0", "references": "markers"}}, Path("c.toml"))

    def submit(*_args: object) -> bool:
        return False

    with pytest.raises(CameraError, match=r"no <sysid>\.png in it"):
        open_vision({"device": "0", "references": str(tmp_path)}, CAMERA, SimClock(), submit,
                    None)
    with pytest.raises(ReferenceError, match="no such folder"):
        open_vision({"device": "0", "references": str(tmp_path / "nope")}, CAMERA,
                    SimClock(), submit, None)
    cv2.imwrite(str(tmp_path / "2.png"), marker_image(1))
    # The references are read (the first boat's built), then the camera is opened.
    with pytest.raises(CameraError, match="could not be opened"):
        open_vision({"device": str(tmp_path / "no-camera.avi"), "references": str(tmp_path)},
                    CAMERA, SimClock(), submit, None)
