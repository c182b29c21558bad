"""Issue 11's "Peers": a .plan written by `corral station plan` loads in MAVSDK's
QGroundControl importer (the real C++ library) as the very mission the station would
upload (its plan.json), item for item. Needs the planner (`mission.planner`)."""

from __future__ import annotations

import importlib.util
import json
import math
import struct
from pathlib import Path

import pytest
from mavsdk.plugins.mission_raw import MissionRaw

from mission.station.planning import read_plan_dir
from tests.sitl.mavsdk_gcs import mavsdk_on
from tests.sitl.missions import FRAME
from tests.sitl.sim_process import SimProcess
from tests.test_cli import corral


def _f32(v: float) -> object:
    return "nan" if math.isnan(v) else struct.unpack("<f", struct.pack("<f", v))[0]


def _key(i) -> tuple:  # type: ignore[no-untyped-def]
    return (i.seq, i.frame, i.command, i.autocontinue,
            *(_f32(p) for p in (i.param1, i.param2, i.param3, i.param4)), i.x, i.y)


@pytest.mark.skipif(importlib.util.find_spec("mission.planner") is None,
                    reason="needs mission.planner (branch h/planner)")
def test_mavsdk_imports_the_stations_plan_files_as_the_station_uploads_them(
        sim: SimProcess, port: int, tmp_path: Path) -> None:
    lat, lon = FRAME.to_lat_lon(30.0, 10.0)
    boats = ";".join(f"{i + 1}:{a},{b}" for i, (a, b) in
                     enumerate(FRAME.to_lat_lon(0.0, 6.0 * i) for i in range(4)))
    out = tmp_path / "plan"
    r = corral("station", "plan", "--circle", f"{lat},{lon},0.8", "--boats", boats,
               "--boom-length", "10", "--out", str(out))
    assert r.returncode == 0, r.stderr
    plan = read_plan_dir(out)
    assert json.loads((out / "formation.geojson").read_text())["type"] == "FeatureCollection"
    with mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, sim.log()
        mission = MissionRaw(system)
        for sid, items in plan.missions.items():
            imported = mission.import_qgroundcontrol_mission(str(out / f"boat-{sid}.plan"))
            assert [_key(i) for i in imported.mission_items] == [_key(i) for i in items]
