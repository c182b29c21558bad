"""`corral sim --world FILE`: a good file loads where it says; a bad one names its field."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from companion.geo import LocalFrame
from sim.cli import main as sim_main
from sim.containment import to_lat_lon
from sim.world import DEFAULT_ORIGIN
from sim.world_file import BoatStart, Spill, WorldFile, WorldFileError, load_world, parse_world

LAT0, LON0 = DEFAULT_ORIGIN


def good() -> dict:
    return {
        "boom_length_m": 10.0,
        "boats": [{"lat_deg": LAT0 + 5e-5, "lon_deg": LON0, "heading_deg": 270.0},
                  {"lat_deg": LAT0, "lon_deg": LON0 + 6e-5, "boom_length_m": 12.0}],
        "spill": {"circle": {"lat_deg": LAT0, "lon_deg": LON0, "radius_m": 2.0},
                  "particles": 100},
    }


def error_of(doc: object) -> str:
    text = doc if isinstance(doc, str) else json.dumps(doc)
    with pytest.raises(WorldFileError) as e:
        parse_world(text, "w.json")
    return str(e.value)


def test_a_good_file_loads_with_its_defaults_and_round_trips() -> None:
    w = parse_world(json.dumps(good()))
    assert (w.origin_lat_deg, w.origin_lon_deg) == DEFAULT_ORIGIN
    assert [b.boom_length_m for b in w.boats] == [10.0, 12.0]  # the default, and its own
    assert [b.heading_deg for b in w.boats] == [270.0, 0.0]
    assert w.spill is not None and w.spill.particles == 100 and w.boom_section_m == 0.5
    assert parse_world(w.to_json()) == w


def test_a_world_built_in_code_is_checked_like_a_file() -> None:
    boats = (BoatStart(LAT0, LON0, 0.0, 10.0), BoatStart(LAT0, LON0 + 1e-4, 90.0, 10.0))
    square = [(LAT0, LON0), (LAT0, LON0 + 1e-4), (LAT0 + 1e-4, LON0 + 1e-4), (LAT0 + 1e-4, LON0)]
    world = WorldFile(LAT0, LON0, boats, Spill.outline(square, 50, "ring_closed"), 0.5)
    assert world.checked() == world
    bad = WorldFile(LAT0, LON0, boats, Spill.circle(LAT0, LON0, -1.0, 50), 0.5)
    with pytest.raises(WorldFileError, match=r"spill\.circle\.radius_m"):
        bad.checked()


def test_a_circle_spill_is_where_the_file_puts_it() -> None:
    doc = good()
    doc["spill"]["circle"].update(lat_deg=LAT0 + 1e-4, radius_m=3.0)  # ≈ 11 m north
    w = parse_world(json.dumps(doc))
    frame = LocalFrame(*DEFAULT_ORIGIN)
    outline = w.spill.polygon_en_m(frame)  # type: ignore[union-attr]
    north_m = math.radians(1e-4) * 6_378_137.0  # by hand, a sphere: 11.1 m
    cx = sum(p[0] for p in outline) / len(outline)
    cy = sum(p[1] for p in outline) / len(outline)
    assert abs(cx) < 0.01 and math.isclose(cy, north_m, rel_tol=0.01)
    assert all(math.isclose(math.hypot(x - cx, y - cy), 3.0, rel_tol=1e-6) for x, y in outline)
    lat_lon = to_lat_lon(outline, frame)  # and back to where the file put it
    assert math.isclose(sum(p[0] for p in lat_lon) / 64, LAT0 + 1e-4, abs_tol=1e-9)
    assert math.isclose(sum(p[1] for p in lat_lon) / 64, LON0, abs_tol=1e-9)


@pytest.mark.parametrize(("doc", "field"), [
    ("", "empty file"),
    ('{"boom_length_m": 10, "boats": [{"lat_deg": 30.6', "line 1 column"),
    ('{"boom_length_m": 10, "boats": [{"lat_deg": NaN, "lon_deg": -96.339}]}',
     "boats[0].lat_deg: must be finite"),
    ('{"boom_length_m": Infinity, "boats": []}', "boom_length_m: must be finite"),
    ([1, 2], "expected an object, got an array"),
])
def test_broken_json_is_refused_with_where(doc: object, field: str) -> None:
    assert field in error_of(doc)


def mutate(path: str, value: object) -> dict:
    """`good()` with the value at a dotted path (`boats.1.heading_deg`) replaced; a
    value of `KeyError` deletes it."""
    doc = good()
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    node = doc
    for k in keys[:-1]:
        node = node[k]
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return doc


@pytest.mark.parametrize(("path", "value", "message"), [
    ("boats", "four", "boats: expected an array, got a string"),
    ("boats", [], "boats: 0 boats; 1..50 allowed"),
    ("boats.1.heading_deg", "north", "boats[1].heading_deg: expected a number, got a string"),
    ("boats.0.lat_deg", True, "boats[0].lat_deg: expected a number, got a boolean"),
    ("boats.0.lon_deg", KeyError, "boats[0].lon_deg: missing"),
    ("boats.0.colour", "orange", "boats[0].colour: unknown key"),
    ("boom_lenght_m", 10.0, "boom_lenght_m: unknown key"),
    ("boom_length_m", -1.0, "boom_length_m: -1 is outside (0, 500]"),
    ("boom_length_m", KeyError, "boom_length_m: missing"),
    ("boats.1.boom_length_m", 0.2, "boats[1].boom_length_m: 0.2 m is shorter than one section"),
    ("boats.1.lat_deg", LAT0 + 1.0, "boats[1].lat_deg: 110.9 km from the origin"),
    ("spill.particles", 1.5, "spill.particles: expected an integer, got 1.5"),
    ("spill.particles", None, "spill.particles: expected an integer, got null"),
    ("spill.circle.radius_m", 0, "spill.circle.radius_m: 0 is outside (0, 1000]"),
    ("spill.polygon", [[LAT0, LON0], [LAT0, LON0 + 1e-5], [LAT0 + 1e-5, LON0]],
     "spill: give exactly one of 'circle' and 'polygon'"),
    ("origin", {"lat_deg": 95.0, "lon_deg": 0.0}, "origin.lat_deg: 95 is outside [-89, 89]"),
])
def test_a_bad_field_is_named(path: str, value: object, message: str) -> None:
    assert message in error_of(mutate(path, value))


@pytest.mark.parametrize(("polygon", "message"), [
    ([[LAT0, LON0], [LAT0, LON0 + 1e-5]], "spill.polygon: 2 vertices; at least 3 needed"),
    ([[LAT0, LON0], [LAT0, LON0 + 1e-5], [LAT0, LON0 + 2e-5]], "spill.polygon: encloses no area"),
    ([[LAT0, LON0], [LAT0 + 1e-5, LON0 + 3e-5], [LAT0, LON0 + 3e-5], [LAT0 + 2e-5, LON0]],
     "spill.polygon: its edges cross"),
    ([[LAT0, LON0], [LAT0, LON0 + 1e-5], [LAT0]], "spill.polygon[2]: expected [lat_deg, lon_deg]"),
    ([[LAT0, LON0], [LAT0, LON0 + 1e-5], [LAT0, "x"]],
     "spill.polygon[2].lon_deg: expected a number"),
])
def test_a_bad_polygon_is_named(polygon: list, message: str) -> None:
    doc = good()
    doc["spill"] = {"polygon": polygon, "particles": 10}
    assert message in error_of(doc)


def test_a_polygon_spill_closed_geojson_style_loads() -> None:
    doc = good()
    ring = [[LAT0, LON0], [LAT0, LON0 + 4e-5], [LAT0 + 4e-5, LON0 + 4e-5], [LAT0, LON0]]
    doc["spill"] = {"polygon": ring, "particles": 10}
    spill = parse_world(json.dumps(doc)).spill
    assert spill is not None and len(spill.polygon_lat_lon_deg) == 3  # type: ignore[arg-type]


def test_the_documented_example_loads() -> None:
    text = (Path(__file__).parents[2] / "docs" / "world-file.md").read_text()
    (example,) = re.findall(r"```json\n(.*?)```", text, re.S)
    w = parse_world(example)
    assert len(w.boats) == 4 and w.spill is not None


def test_corral_sim_refuses_a_bad_world_file_by_name(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "w.json"
    bad.write_text(json.dumps(mutate("boats.1.lon_deg", "west")))
    assert sim_main(["--world", str(bad), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "boats[1].lon_deg: expected a number" in err
    bad.write_text(json.dumps(good()))
    assert sim_main(["--world", str(bad), "--boats", "3", "--duration", "1"]) == 2
    assert "--boats 3, but" in capsys.readouterr().err
    assert sim_main(["--world", str(tmp_path / "none.json")]) == 2
    assert "none.json" in capsys.readouterr().err
    assert load_world(bad).boats  # and the good file is untouched


def test_the_bench_ring_puts_each_reel_the_asked_distance_from_the_next_bow() -> None:
    from sim.bench_formation import ring_world
    from sim.fleet import bow_anchor, stern_anchor
    from sim.formation import start_pose
    from sim.world import World, WorldSpec

    for boats in (3, 4, 6):
        spec = ring_world(boats, 10.0, 0, fill=0.8)
        w = World(WorldSpec(spec.origin_lat_deg, spec.origin_lon_deg))
        hulls = [w.add_boat(*start_pose(w, b)) for b in spec.boats]
        for k in range(boats):
            a, b = hulls[k], hulls[(k + 1) % boats]
            gap = math.dist(a.hull.body.local_to_world(stern_anchor(a)),
                            b.hull.body.local_to_world(bow_anchor(b)))
            assert math.isclose(gap, 8.0, abs_tol=1e-3), (boats, k, gap)
