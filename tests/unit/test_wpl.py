"""QGC WPL 110 files: exact round trips, pymavlink's mavwp as the peer reading them with
the Corral dialect, and bad files named by line."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavwp

from autopilot_bridge.dialect import mavlink as M
from mission.dialect.build import MODULE_PATH
from mission.items import MissionItem, item
from mission.planner import BoatStart, plan_formation
from mission.regions import Region
from mission.wpl import WplError, read_wpl, write_wpl

LAT0, LON0 = 30.6190, -96.3390


def at(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, LAT0, LON0, 0.0)
    return float(lat), float(lon)


def last_boats_mission() -> list[MissionItem]:
    """The boat that closes the ring: every chain step but the holds' first."""
    boats = [BoatStart(i + 1, *at(-40.0, 5.0 * i)) for i in range(4)]
    plan = plan_formation(Region.from_circle(LAT0, LON0, 6.0), boats, 30.0, 4)
    return plan.missions[plan.order[-1]]


def fields(i: MissionItem) -> tuple:
    return (*i.comparable(), i.current, i.autocontinue)


def test_a_formation_mission_round_trips_exactly(tmp_path: Path) -> None:
    items = last_boats_mission()
    write_wpl(tmp_path / "m.txt", items)
    assert [fields(i) for i in read_wpl(tmp_path / "m.txt")] == [fields(i) for i in items]


def test_latitudes_are_written_as_the_exact_degE7() -> None:
    from mission.formats import degrees_text
    assert degrees_text(306190000) == "30.6190000"
    assert degrees_text(-963390001) == "-96.3390001"
    assert degrees_text(-5) == "-0.0000005"
    for v in (306190000, -963390001, -5, 2**31 - 1, -(2**31)):
        assert round(float(degrees_text(v)) * 1e7) == v


def _corral_dialect():  # type: ignore[no-untyped-def]
    """The committed dialect module, loaded from its file as any pymavlink user would."""
    spec = importlib.util.spec_from_file_location("corral_user", MODULE_PATH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pymavlink_reads_our_file_and_the_dialect_names_the_chain_steps(tmp_path: Path) -> None:
    items = last_boats_mission()
    path = tmp_path / "m.txt"
    write_wpl(path, items)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(items)
    dialect = _corral_dialect()
    names = [dialect.enums["MAV_CMD"][loader.wp(k).command].name for k in range(loader.count())]
    # Any detour way-points before the station's one collapse into it.
    steps = [n for k, n in enumerate(names)
             if not (n == "MAV_CMD_NAV_WAYPOINT" and names[k + 1] == n)]
    assert steps == [
        "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_NAV_WAYPOINT", "MAV_CMD_CORRAL_WAIT_FORMATION_START",
        "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_CORRAL_NAV_DOCK", "MAV_CMD_CORRAL_NAV_SEPARATE",
        "MAV_CMD_CORRAL_NAV_CLOSE_RING", "MAV_CMD_CORRAL_NAV_SEPARATE",
        "MAV_CMD_NAV_LOITER_UNLIM"]
    for k, it in enumerate(items):
        w = loader.wp(k)
        assert (w.seq, w.frame, w.command, w.autocontinue) == (it.seq, it.frame, it.command, 1)
        assert round(w.x * 1e7) == it.x and round(w.y * 1e7) == it.y
        for ours, theirs in zip((it.param1, it.param2, it.param3, it.param4),
                                (w.param1, w.param2, w.param3, w.param4), strict=True):
            assert (math.isnan(ours) and math.isnan(theirs)) or ours == theirs


def test_we_read_what_pymavlink_saves(tmp_path: Path) -> None:
    # mavwp writes %f: six decimals, so positions come back within 0.05 µdeg (5 mm).
    items = last_boats_mission()
    write_wpl(tmp_path / "ours.txt", items)
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "ours.txt"))
    loader.save(str(tmp_path / "theirs.txt"))
    back = read_wpl(tmp_path / "theirs.txt")
    assert [(i.seq, i.frame, i.command) for i in back] == [(i.seq, i.frame, i.command)
                                                            for i in items]
    for a, b in zip(back, items, strict=True):
        assert abs(a.x - b.x) <= 5 and abs(a.y - b.y) <= 5
        assert a.param1 == pytest.approx(b.param1, abs=1e-6)


GOOD = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t30.619\t-96.339\t0\t1\n"


@pytest.mark.parametrize(("data", "match"), [
    (b"", "the file is empty"),
    (b"QGC WPL 100\n", r"line 1: 'QGC WPL 100' is not 'QGC WPL 110' \(version 100"),
    (b"waypoints\n", "line 1: 'waypoints' is not"),
    ((GOOD + "1\t0\t3\t16\t0\t0\t0").encode(), "line 3: 7 fields; a way-point line has 12"),
    (GOOD.replace("30.619", "north").encode(),
     r"line 2: field 9 \(x \(latitude\)\): 'north' is not a number"),
    (GOOD.replace("30.619", "91.5").encode(), r"line 2: field 9 .*91.5 outside -90..90"),
    (GOOD.replace("\t16\t", "\t1.6e1\t").encode(), r"line 2: field 4 \(command\): .*whole"),
    (GOOD.replace("0\t1\t0\t16", "3\t1\t0\t16").encode(), "line 2: seq 3, expected 0"),
    (GOOD.replace("-96.339", "inf").encode(), r"line 2: field 10 .* must be finite"),
    ((GOOD + "# a comment, caf\u00e9\n").encode("latin-1"), "line 3: byte 0xe9 is not UTF-8"),
    (b"QGC WPL 110\n\x00\x01\x02", "binary data"),
])
def test_a_bad_file_names_the_line(tmp_path: Path, data: bytes, match: str) -> None:
    path = tmp_path / "bad.txt"
    path.write_bytes(data)
    with pytest.raises(WplError, match=match):
        read_wpl(path)


def test_comments_and_blank_lines_are_skipped_and_nan_reads(tmp_path: Path) -> None:
    path = tmp_path / "m.txt"
    path.write_text("QGC WPL 110\n# home\n\n" + GOOD.splitlines()[1].replace("\t0\t0\t0\t0\t",
                                                                           "\t0\t0\t0\tnan\t")
                    + "\n", encoding="utf-8")
    (wp,) = read_wpl(path)
    assert math.isnan(wp.param4) and wp.x == 306190000 and wp.current == 1


def test_an_infinite_param_is_refused_and_the_old_file_kept(tmp_path: Path) -> None:
    path = tmp_path / "m.txt"
    path.write_text(GOOD, encoding="utf-8")
    with pytest.raises(WplError, match=r"items\[0\]: an infinite param"):
        write_wpl(path, [item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, math.inf)])
    assert path.read_text(encoding="utf-8") == GOOD


@settings(max_examples=100, deadline=None)
@given(lines=st.lists(st.lists(st.sampled_from(["0", "1", "16", "-1", "nan", "inf", "1e400",
                                                "30.6", "x", "", "9" * 30, "2.5"]),
                               min_size=10, max_size=13), max_size=4),
       raw=st.binary(max_size=40))
def test_no_line_makes_the_reader_fail_any_other_way(tmp_path_factory: pytest.TempPathFactory,
                                                     lines: list[list[str]], raw: bytes) -> None:
    path = tmp_path_factory.mktemp("wpl") / "m.txt"
    for data in (("QGC WPL 110\n" + "\n".join("\t".join(f) for f in lines)).encode(),
                 b"QGC WPL 110\n" + raw):
        path.write_bytes(data)
        try:
            read_wpl(path)
        except WplError:
            pass
