"""A .plan written by the planner's formats loads in MAVSDK's QGroundControl importer (the
real C++ library), item for item, and the imported mission uploads to `corral sim`.

MAVSDK's `MissionRaw` needs a System, which it has only once a vehicle's heartbeat is heard,
so the importer runs against `corral sim` on loopback."""

from __future__ import annotations

import math
import struct
from pathlib import Path

from mavsdk.plugins.mission_raw import MissionRaw

from mission.items import MissionItem
from mission.plan_file import FenceCircle, FencePolygon, PlanFile, RallyPoint, write_plan
from mission.planner import BoatStart, plan_formation
from mission.regions import Region
from tests.sitl.mavsdk_gcs import key, mavsdk_on
from tests.sitl.missions import FRAME
from tests.sitl.sim_process import SimProcess


def _f32(v: float) -> object:
    return "nan" if math.isnan(v) else struct.unpack("<f", struct.pack("<f", v))[0]


def ours(i: MissionItem) -> tuple:
    return (i.seq, i.frame, i.command, i.autocontinue, *(_f32(p) for p in
            (i.param1, i.param2, i.param3, i.param4)), i.x, i.y, _f32(i.z), i.mission_type)


def theirs(i) -> tuple:  # type: ignore[no-untyped-def]
    return (i.seq, i.frame, i.command, i.autocontinue, *(_f32(p) for p in
            (i.param1, i.param2, i.param3, i.param4)), i.x, i.y, _f32(i.z), i.mission_type)


def test_mavsdk_imports_a_formation_plan_with_fence_and_rally_as_written(
        sim: SimProcess, port: int, tmp_path: Path) -> None:
    centre = FRAME.to_lat_lon(30.0, 0.0)
    boats = [BoatStart(i + 1, *FRAME.to_lat_lon(0.0, 5.0 * i)) for i in range(4)]
    plan = plan_formation(Region.from_circle(*centre, 6.0), boats, 30.0, 4)
    files = plan.plan_files()
    closer = plan.order[-1]  # the boat with every step: dock, separate, close the ring
    fence = (FencePolygon((FRAME.to_lat_lon(-20, -40), FRAME.to_lat_lon(-20, 40),
                           FRAME.to_lat_lon(80, 40), FRAME.to_lat_lon(80, -40))),
             FenceCircle(*centre, 6.0, inclusion=False))
    rally = (RallyPoint(*FRAME.to_lat_lon(-5.0, 0.0), 0.0),)
    path = tmp_path / "closer.plan"
    write_plan(path, PlanFile(files[closer].mission, fence, rally,
                              files[closer].home_lat_lon_alt))
    expected = PlanFile(files[closer].mission, fence, rally)
    with mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, sim.log()
        mission = MissionRaw(system)
        imported = mission.import_qgroundcontrol_mission(str(path))
        assert [theirs(i) for i in imported.mission_items] == \
            [ours(i) for i in expected.mission]
        assert [theirs(i) for i in imported.geofence_items] == \
            [ours(i) for i in expected.fence_items()]
        assert [theirs(i) for i in imported.rally_items] == \
            [ours(i) for i in expected.rally_items()]
        # And the vehicle takes the imported mission and gives it back unchanged.
        mission.upload_mission(imported.mission_items)
        assert [key(i) for i in mission.download_mission()] == \
            [key(i) for i in imported.mission_items]
