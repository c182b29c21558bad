"""The scale table: its file format, its interpolation against the pinhole law worked by
hand, and the table `corral vision calibrate` builds from simulated frames against the
hull's data sheet (0.35 m freeboard) and the camera's focal length.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.cli import main as corral
from companion.vision.scale_table import DEFAULT_TABLE, ScaleTable, ScaleTableError
from sim.vision_cli import calibrate

F_PX = 320 / math.tan(math.radians(35))
FREEBOARD_M = 0.35


def test_interpolation_is_exact_for_a_pinhole_between_and_beyond_rows() -> None:
    # h = k / (r − d): a pinhole seeing a face d nearer than the range; linear in 1/h.
    k, d = 160.0, 0.3
    ranges = (1.0, 2.0, 4.0, 8.0)
    table = ScaleTable(tuple(k / (r - d) for r in ranges), ranges)
    for r in (1.0, 1.37, 3.0, 5.5, 8.0, 10.0):  # 10 m: past the last row
        assert table.range_for(k / (r - d)) == pytest.approx(r, rel=1e-9)


def test_saved_table_loads_back_the_same(tmp_path: Path) -> None:
    table = ScaleTable((300.0, 150.0, 75.5), (1.0, 2.0, 4.0))
    table.save(tmp_path / "t.txt")
    assert ScaleTable.load(tmp_path / "t.txt") == table


@pytest.mark.parametrize("body, line, says", [
    ("300 1.0\n150 two\n", 2, "expected 'height_px range_m'"),
    ("300 1.0\n150 2.0 7\n", 2, "expected 'height_px range_m'"),
    ("# header\n300 1.0\n150 2.0\n160 3.0\n", 4, "near to far"),
    ("300 1.0\n-5 2.0\n", 2, "positive"),
    ("300 1.0\nnan 2.0\n", 2, "positive"),
])
def test_a_bad_table_names_its_bad_line(tmp_path: Path, body: str, line: int,
                                        says: str) -> None:
    path = tmp_path / "bad.txt"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(ScaleTableError, match=f"bad.txt:{line}: .*{says}"):
        ScaleTable.load(path)


def test_too_short_or_missing_tables_are_refused(tmp_path: Path) -> None:
    (tmp_path / "one.txt").write_text("300 1.0\n", encoding="utf-8")
    with pytest.raises(ScaleTableError, match="at least two rows"):
        ScaleTable.load(tmp_path / "one.txt")
    with pytest.raises(ScaleTableError, match=r"nope\.txt"):
        ScaleTable.load(tmp_path / "nope.txt")


def test_calibration_from_sim_frames_follows_the_hulls_pinhole_height() -> None:
    table = calibrate(views=2, seed=5)
    assert table.range_m[0] < 1.5 and table.range_m[-1] >= 8.0
    for h, r in zip(table.height_px, table.range_m, strict=True):
        if r >= 3.0:
            # The table's height is on-axis: h = f·0.35 / (r − d), the nearest point of the
            # hull d = 0.25–0.56 m (side to corner) nearer than its centre. So
            # h·r / (f·0.35) = r / (r − d) lies in [1, 1.22] from 3 m, ± a pixel of h.
            ratio = h * r / (F_PX * FREEBOARD_M)
            assert 1.0 - 1.5 / h <= ratio <= 1.22 + 1.5 / h, (h, r)


def test_shipped_table_loads_and_calibrate_command_writes_one(tmp_path: Path) -> None:
    shipped = ScaleTable.load(DEFAULT_TABLE)
    assert len(shipped.range_m) >= 10
    out = tmp_path / "table.txt"
    assert corral(["vision", "calibrate", "--views", "1", "--out", str(out)]) == 0
    made = ScaleTable.load(out)
    assert made.range_for(50.0) == pytest.approx(shipped.range_for(50.0), rel=0.1)
