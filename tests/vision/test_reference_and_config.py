"""Reference images from a photo file, and the `[camera]` table of `corral run`'s config.

The photo here is the simulator's printed marker written to PNG by `corral vision
reference` (the artwork a real boat carries), read back as a file and matched against
a rendered frame whose true box the simulator gives.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import main as corral
from companion.clock import SimClock
from companion.frames import CameraError
from companion.service import ConfigError, check_config
from companion.vision.detector import FastSiftDetector
from companion.vision.pipeline import open_vision
from companion.vision.reference import ReferenceError, ReferenceImage
from sim.vision_accuracy import iou
from sim.vision_cli import staged_frame
from tests.vision.scenes import CAMERA


def test_a_photo_of_the_artwork_finds_its_boat(tmp_path: Path) -> None:
    photo = tmp_path / "boat1.png"
    assert corral(["vision", "reference", "--boat", "1", str(photo)]) == 0
    reference = ReferenceImage.load(photo)
    stage = staged_frame(2.5, math.radians(10), math.radians(70), "river", seed=4)
    assert stage.truth is not None
    found = FastSiftDetector(reference).detect(stage.frame.image)
    assert found is not None and iou(found.box_px, stage.truth.bbox_px) >= 0.7


def test_bad_reference_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(ReferenceError, match=r"missing\.png: no such"):
        ReferenceImage.load(tmp_path / "missing.png")
    (tmp_path / "notes.png").write_text("not an image", encoding="utf-8")
    with pytest.raises(ReferenceError, match=r"notes\.png: not an image"):
        ReferenceImage.load(tmp_path / "notes.png")
    cv2.imwrite(str(tmp_path / "tiny.png"), np.zeros((10, 10), np.uint8))
    with pytest.raises(ReferenceError, match="too small"):
        ReferenceImage.load(tmp_path / "tiny.png")


def test_camera_table_is_part_of_the_config_schema() -> None:
    check_config({"camera": {"device": "0", "api": "v4l2", "reference": "t.png",
                             "detector": "orb", "scale_table": "s.txt"}}, Path("c.toml"))
    with pytest.raises(ConfigError, match=r"unknown key camera\.devise"):
        check_config({"camera": {"devise": "0"}}, Path("c.toml"))
    with pytest.raises(ConfigError, match=r"camera\.device .* must be a str"):
        check_config({"camera": {"device": 0}}, Path("c.toml"))


def test_open_vision_names_what_is_missing_or_wrong(tmp_path: Path) -> None:
    photo = tmp_path / "boat1.png"
    corral(["vision", "reference", "--boat", "1", str(photo)])

    def submit(*_args: object) -> bool:
        return False

    with pytest.raises(CameraError, match="reference image"):
        open_vision({"device": "0"}, CAMERA, SimClock(), submit, None)
    with pytest.raises(CameraError, match=r"camera\.detector = 'surf'"):
        open_vision({"device": "0", "reference": str(photo), "detector": "surf"}, CAMERA,
                    SimClock(), submit, None)
    with pytest.raises(CameraError, match="could not be opened"):
        open_vision({"device": str(tmp_path / "no-camera.avi"), "reference": str(photo)},
                    CAMERA, SimClock(), submit, None)
