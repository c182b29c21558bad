from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from params import ParamDef, ParamError, ParamStore, ParamType
from params.catalog import all_params, metadata_json, reference_markdown
from params.registry import UNITS, check_catalog


def real(name: str = "WP_RADIUS", default: float = 2.0, units: str = "m") -> ParamDef:
    return ParamDef(name, ParamType.REAL32, default, 0.5, 50.0, units, "A radius.")


def test_the_catalog_is_valid_and_names_fit_mavlink() -> None:
    defs = all_params()
    assert len({d.name for d in defs}) == len(defs)
    for d in defs:
        assert len(d.name) <= 16
        assert d.units in UNITS
        assert d.min <= d.default <= d.max


def test_colliding_names_are_refused() -> None:
    with pytest.raises(ParamError, match="declared twice"):
        check_catalog([real(), real()])


def test_unknown_units_are_refused() -> None:
    with pytest.raises(ParamError, match="unknown units"):
        check_catalog([real(units="furlongs")])


def test_default_out_of_range_is_refused() -> None:
    with pytest.raises(ParamError, match="outside"):
        check_catalog([real(default=99.0)])


def test_name_longer_than_sixteen_is_refused() -> None:
    with pytest.raises(ParamError, match=r"1\.\.16"):
        check_catalog([real(name="A_VERY_LONG_NAME_X")])


def test_set_validates_persists_and_keeps_old_value_on_refusal(tmp_path: Path) -> None:
    path = tmp_path / "p.parm"
    store = ParamStore([real()], path)
    assert store.set("WP_RADIUS", 3.0) == 3.0
    for bad in (math.nan, math.inf, 100.0, 0.1):
        with pytest.raises(ParamError):
            store.set("WP_RADIUS", bad)
        assert store.get("WP_RADIUS") == 3.0
    assert ParamStore([real()], path).get("WP_RADIUS") == 3.0
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write left no temp file


def test_integer_parameter_refuses_fractions() -> None:
    d = ParamDef("SYSID_THISMAV", ParamType.INT32, 1, 1, 255, "", "System id.")
    store = ParamStore([d])
    with pytest.raises(ParamError, match="not an integer"):
        store.set("SYSID_THISMAV", 2.5)
    assert store.set("SYSID_THISMAV", 7.0) == 7


def test_bad_parameter_file_names_the_line_and_boots_on_defaults(tmp_path: Path) -> None:
    path = tmp_path / "p.parm"
    for n, (text, says) in enumerate([
            ("# comment\nWP_RADIUS banana\n", r"p\.parm:2: 'banana' is not a number"),
            ("# comment\nWP_RADIUS 3.0\nWP_RADIUS 4.0\n", r"p\.parm:3: WP_RADIUS given twice"),
            ("WP_RADIUS 500\n", r"p\.parm:1: WP_RADIUS: 500 outside"),
    ], start=1):
        path.write_text(text)
        store = ParamStore([real()], path)
        assert store.get("WP_RADIUS") == 2.0
        assert any(re.search(says, notice.text) for notice in store.notices), store.notices
        assert (tmp_path / f"p.parm.bad-{n}").read_text() == text


def test_an_unknown_name_in_the_file_is_not_fatal(tmp_path: Path) -> None:
    path = tmp_path / "p.parm"
    path.write_text("NOT_A_PARAM 1\nWP_RADIUS 3.0\n")
    store = ParamStore([real()], path)
    assert store.get("WP_RADIUS") == 3.0
    assert any(":1: unknown parameter 'NOT_A_PARAM'" in n.text or
               ":1: unknown parameter NOT_A_PARAM" in n.text for n in store.notices)


def test_reference_lists_every_parameter() -> None:
    text = reference_markdown()
    for d in all_params():
        assert f"`{d.name}`" in text


def test_committed_reference_matches_the_declarations() -> None:
    committed = Path(__file__).parents[2] / "docs" / "parameters.md"
    assert committed.read_text() == reference_markdown(), \
        "docs/parameters.md is stale: regenerate it with `corral params > docs/parameters.md`"


def test_committed_metadata_json_matches_the_declarations() -> None:
    committed = Path(__file__).parents[2] / "docs" / "parameters.json"
    assert committed.read_text() == metadata_json(), \
        "docs/parameters.json is stale: regenerate it with `corral params --json`"
    doc = json.loads(committed.read_text())
    assert {p["name"] for p in doc["parameters"]} == {d.name for d in all_params()}
