"""Reading a formation's ground truth back from a recording laid out as docs/world-file.md
says `corral sim --record` writes it (truth.jsonl, formation.jsonl)."""

from __future__ import annotations

import json
from pathlib import Path

from sim import formation_truth


def _write(d: Path) -> None:
    d.mkdir()
    (d / "meta.json").write_text(json.dumps({"origin_lat_lon_deg": [30.619, -96.339]}))
    with open(d / "truth.jsonl", "w") as f:
        for k in range(30):  # 0.1 s apart: 3 s
            f.write(json.dumps({"t": 0.1 * k, "boats": [
                {"id": 1, "north_m": 0.1 * k, "east_m": 0.0, "heading_rad": 0.0},
                {"id": 2, "north_m": 0.0, "east_m": 5.0, "heading_rad": 1.0}]}) + "\n")
    boom = {"giver": 1, "receiver": 2, "deployed_m": 4.0, "length_m": 10.0,
            "points_en_m": [[0.0, 0.0], [2.5, 0.5], [5.0, 0.0]]}
    lines = [{"t": 1.0, "booms": [boom]},
             {"t": 1.5, "latches": [{"t": 1.5, "docker": 2, "target": 1, "refused": ""},
                                    {"t": 1.5, "docker": 2, "target": 1,
                                     "refused": "already joined by a boom"}]},
             {"t": 2.0, "booms": [boom], "oil_en_m": [[1.0, 1.0], [9.0, 9.0]],
              "ring_closed": False, "contained_fraction": 0.0},
             {"t": 7.0, "booms": [boom], "oil_en_m": [[1.0, 1.0]], "ring_closed": True,
              "contained_fraction": 1.0}]
    (d / "formation.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines)
                                       + '{"t": 8.0, "bo')  # cut short mid-line


def test_reads_tracks_booms_oil_latches_and_the_close(tmp_path: Path) -> None:
    _write(tmp_path / "rec")
    truth = formation_truth.read(tmp_path / "rec", every_s=1.0)
    assert truth.origin_lat_lon_deg == (30.619, -96.339)
    assert [round(t, 1) for t, *_ in truth.tracks[1]] == [0.0, 1.0, 2.0]
    assert truth.has_formation and len(truth.formation) == 3
    assert len(truth.latches) == 2 and truth.latches[1]["refused"]
    assert truth.first_closed_s() == 7.0
    last = truth.last_with_oil()
    assert last is not None and last.t_s == 7.0 and last.contained_fraction == 1.0
    n, e, _h = truth.boats_at(1.5)[1]
    assert (round(n, 1), e) == (1.0, 0.0)


def test_a_recording_without_a_world_has_no_formation(tmp_path: Path) -> None:
    d = tmp_path / "rec"
    d.mkdir()
    (d / "meta.json").write_text(json.dumps({"origin_lat_lon_deg": [1.0, 2.0]}))
    truth = formation_truth.read(d)
    assert not truth.has_formation and truth.last_with_oil() is None
    assert truth.first_closed_s() is None
