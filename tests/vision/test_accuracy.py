"""Detection, tracking and range against the simulator's ground truth, by range bin.

Frames are rendered in `calm`, `river` and `choppy`, at ranges 0.5–8 m, bearings across
the field of view and approach angles all round (`sim.vision_accuracy`), recorded to PNG
with their ground truth and read back; three views a bin a sea state, five tracked
frames each, judged against the true box (IoU ≥ 0.5), the
projected true centre and the true range. A second detector built for another boat's
artwork runs on the same frames: anything it finds is a false detection.

The bounds, and why (the full table is in `corral bench --vision --vision-table`):
- precision ≥ 0.9: a detection must be the right boat (another's artwork never matched);
- FAST+SIFT recall ≥ 0.7 from 1 m (the paper's detector worked to 2 m; here the window
  is resampled to the target's size, which carries it to 8 m), ≥ 0.6 nearer, where the
  artwork is larger than the frame; ORB's 11 px binary patches on a 40 px artwork
  recall less: ≥ 0.4;
- tracking (from the true box) precision ≥ 0.95 and recall ≥ 0.85 over half a second;
- centroid: the box's centre is not the hull's projected centre when the hull is seen
  obliquely or cut by the frame: median ≤ 0.25 of the true box's width below 1 m, ≤ 0.15
  beyond, and ≤ 10 px at 4–8 m (about 1° of bearing: 9.1 px a degree);
- range: median ≤ 10 % from 1 m (a pixel of a 20–40 px box is 2.5–5 %, and the nearest
  point of the hull is 0.25–0.56 m nearer than its centre depending on the aspect, ±6 %
  of the table's average at 2–4 m), ≤ 30 % below (past the table's first row, 0.99 m;
  most boxes there are cut by the frame and give no range at all).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.vision.detector import DETECTORS
from companion.vision.reference import ReferenceImage
from companion.vision.scale_table import DEFAULT_TABLE, ScaleTable
from sim.camera import marker_image
from sim.vision_accuracy import format_table, load_views, record_views, score_views, stage_views

RECALL_MIN = {"fast+sift": {0.5: 0.6, 1.0: 0.7, 2.0: 0.7, 4.0: 0.7},
              "orb": {0.5: 0.4, 1.0: 0.4, 2.0: 0.4, 4.0: 0.4}}
CENTROID_REL_MAX = {0.5: 0.25, 1.0: 0.15, 2.0: 0.15, 4.0: 0.15}
RANGE_PCT_MAX = {0.5: 30.0, 1.0: 10.0, 2.0: 10.0, 4.0: 10.0}


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The frames, recorded once for both detectors."""
    directory = tmp_path_factory.mktemp("vision-views")
    assert record_views(stage_views(views_per_bin=3, seed=7), directory) == 36
    return directory


@pytest.mark.parametrize("name", list(DETECTORS))
def test_accuracy_by_range_against_ground_truth(name: str, recording: Path) -> None:
    cls = DETECTORS[name]
    scores = score_views(load_views(recording),
                         cls(ReferenceImage.from_array(marker_image(1), "boat 1")),
                         ScaleTable.load(DEFAULT_TABLE),
                         decoy=cls(ReferenceImage.from_array(marker_image(2), "boat 2")))
    print(format_table(name, scores))
    for (lo, _hi), s in scores.items():
        where = f"{name}, {lo:g} m bin"
        assert s.detect_visible >= 5 and s.track_visible >= 30, f"{where}: too few views"
        assert s.detect_precision >= 0.9, where
        assert s.detect_recall >= RECALL_MIN[name][lo], where
        assert s.track_precision >= 0.95, where
        assert s.track_recall >= 0.85, where
        assert s.centroid_median_rel <= CENTROID_REL_MAX[lo], where
        if lo >= 4.0:
            assert s.centroid_median_px <= 10.0, where
        assert not math.isnan(s.range_median_pct), f"{where}: no range judged"
        assert s.range_median_pct <= RANGE_PCT_MAX[lo], where
