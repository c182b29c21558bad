"""MAVSDK (the real C++ library through the mavsdk 4.x package) flies `corral sim`."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

from mavsdk import Autopilot
from mavsdk.plugins.action import Action
from mavsdk.plugins.mavlink_direct import MavlinkDirect
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from companion.geo import distance_bearing
from params.catalog import all_params
from tests.sitl.mavsdk_gcs import key, mavsdk_on, retry, send_command_long, to_mavsdk
from tests.sitl.missions import FRAME, lawnmower
from tests.sitl.sim_process import SimProcess, wait_until

CLOCK = WallClock()


def test_sees_a_surface_boat(sim: SimProcess, port: int) -> None:
    with mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, sim.log()
        assert system.get_system_id() == 1
        assert system.autopilot_type() == Autopilot.GENERIC
        heartbeats: list[dict] = []
        direct = MavlinkDirect(system)
        direct.subscribe_message("HEARTBEAT",
                                 lambda msg, _: heartbeats.append(json.loads(msg.fields_json)))
        assert wait_until(lambda: heartbeats, 5.0)
        assert heartbeats[0]["type"] == M.MAV_TYPE_SURFACE_BOAT


def test_downloads_every_parameter_and_a_set_survives_restart(state_dir: Path,
                                                              port: int) -> None:
    names = {d.name for d in all_params()}
    with SimProcess(state_dir, port) as proc, mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, proc.log()
        param = Param(system)
        every = param.get_all_params()
        got = {p.name: p.value for p in every.int_params + every.float_params}
        assert set(got) == names
        assert got["SYSID_THISMAV"] == 1 and got["WP_RADIUS"] == 2.0
        param.set_param_float("WP_RADIUS", 4.5)
        param.set_param_int("ARMING_GPS_SATS", 5)
    with SimProcess(state_dir, port) as proc, mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, proc.log()
        param = Param(system)
        assert param.get_param_float("WP_RADIUS") == 4.5
        assert param.get_param_int("ARMING_GPS_SATS") == 5


def test_mission_round_trip_and_qgc_plan_import(sim: SimProcess, port: int,
                                                tmp_path: Path) -> None:
    with mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, sim.log()
        mission = MissionRaw(system)
        items = to_mavsdk(lawnmower(25))
        mission.upload_mission(items)
        assert [key(i) for i in mission.download_mission()] == [key(i) for i in items]

        plan = tmp_path / "survey.plan"
        plan.write_text(json.dumps(qgc_plan(6)))
        imported = mission.import_qgroundcontrol_mission(str(plan))
        assert len(imported.mission_items) == 6
        mission.upload_mission(imported.mission_items)
        down = mission.download_mission()
        assert [key(i) for i in down] == [key(i) for i in imported.mission_items]


def test_arms_flies_the_mission_and_disarms(sim: SimProcess, port: int) -> None:
    items = lawnmower(21)
    with mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, sim.log()
        mission, action, telemetry = MissionRaw(system), Action(system), Telemetry(system)
        reached: list[int] = []
        lock = threading.Lock()

        def on_reached(msg, _):  # type: ignore[no-untyped-def]
            with lock:
                reached.append(json.loads(msg.fields_json)["seq"])

        MavlinkDirect(system).subscribe_message("MISSION_ITEM_REACHED", on_reached)
        mission.upload_mission(to_mavsdk(items))
        retry(action.arm)
        mission.start_mission()
        assert wait_until(mission.is_mission_finished, 60.0), sim.log()
        assert wait_until(lambda: len(reached) == len(items), 5.0)
        assert reached == list(range(len(items)))
        last = items[-1]
        pos = telemetry.position()
        dist, _ = distance_bearing(pos.latitude_deg, pos.longitude_deg, last.x / 1e7,
                                   last.y / 1e7)
        assert dist <= 2.0 + 1.0  # WP_RADIUS, plus what station keeping allows
        action.hold()  # MAVSDK's PX4-layout mode for a generic autopilot: keeps station
        action.disarm()
        assert wait_until(lambda: not telemetry.armed(), 5.0)


def test_unknown_command_unsupported_and_nan_refused(sim: SimProcess, port: int) -> None:
    with mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, sim.log()
        direct = MavlinkDirect(system)
        assert send_command_long(direct, 31999, 1.0) == M.MAV_RESULT_UNSUPPORTED
        assert send_command_long(direct, M.MAV_CMD_DO_CHANGE_SPEED, 1.0, math.nan) == \
            M.MAV_RESULT_DENIED
        assert send_command_long(direct, M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, math.nan,
                                 math.nan) == M.MAV_RESULT_DENIED


def test_ardupilot_identity_gives_rover_modes_and_home_at_item_zero(state_dir: Path,
                                                                    port: int) -> None:
    with SimProcess(state_dir, port) as proc, mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, proc.log()
        Param(system).set_param_int("MAV_AUTOPILOT", M.MAV_AUTOPILOT_ARDUPILOTMEGA)
    with SimProcess(state_dir, port) as proc, mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, proc.log()
        assert system.autopilot_type() == Autopilot.ARDUPILOT
        param = Param(system)
        assert param.get_param_int("SYSID_THISMAV") == 1  # C-cast encoding now
        assert param.get_param_float("WP_RADIUS") == 2.0
        telemetry, action, mission = Telemetry(system), Action(system), MissionRaw(system)
        assert wait_until(lambda: not math.isnan(telemetry.home().latitude_deg), 15.0)
        items = lawnmower(8)
        mission.upload_mission(to_mavsdk(items))
        down = mission.download_mission()
        home = telemetry.home()
        assert abs(down[0].x / 1e7 - home.latitude_deg) < 1e-6
        assert [key(i) for i in down[1:]] == [key(i) for i in to_mavsdk(items)[1:]]
        retry(action.arm)
        action.hold()
        assert wait_until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 5.0)
        mission.start_mission()
        assert wait_until(lambda: telemetry.flight_mode() == FlightMode.MISSION, 5.0)
        assert wait_until(mission.is_mission_finished, 60.0), proc.log()
        action.disarm()


def test_two_boats_are_systems_one_and_two_and_fly_their_own_missions(
        state_dir: Path, port: int) -> None:
    with SimProcess(state_dir, port, boats=2) as proc, mavsdk_on(port) as m:
        assert wait_until(lambda: len(m.get_systems()) == 2, 15.0), proc.log()
        systems = sorted(m.get_systems(), key=lambda s: s.get_system_id())
        assert [s.get_system_id() for s in systems] == [1, 2]
        boats = {s.get_system_id(): (MissionRaw(s), Action(s), Telemetry(s)) for s in systems}
        plans = {}
        for sysid, (mission, _, _) in boats.items():
            east0 = 6.0 * (sysid - 1)  # each boat's own lane
            plans[sysid] = lawnmower(12, east0_m=east0, leg_m=4.0)
            mission.upload_mission(to_mavsdk(plans[sysid]))
        for mission, action, _ in boats.values():
            retry(action.arm)
            mission.start_mission()
        for sysid, (mission, _, telemetry) in boats.items():
            assert wait_until(mission.is_mission_finished, 60.0), proc.log()
            last = plans[sysid][-1]
            pos = telemetry.position()
            dist, _ = distance_bearing(pos.latitude_deg, pos.longitude_deg, last.x / 1e7,
                                       last.y / 1e7)
            assert dist <= 2.0 + 1.0


def qgc_plan(count: int) -> dict:
    """A QGroundControl .plan with `count` way-points, as QGC saves one."""
    home_lat, home_lon = FRAME.to_lat_lon(0.0, 0.0)
    items = []
    for i in range(count):
        lat, lon = FRAME.to_lat_lon(5.0 + 3.0 * i, 2.0 * (i % 2))
        items.append({"type": "SimpleItem", "autoContinue": True, "command": 16,
                      "doJumpId": i + 1, "frame": 3, "params": [0, 0, 0, None, lat, lon, 0],
                      "Altitude": 0, "AltitudeMode": 1, "AMSLAltAboveTerrain": None})
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 0, "vehicleType": 11, "cruiseSpeed": 1,
                    "hoverSpeed": 1, "plannedHomePosition": [home_lat, home_lon, 0],
                    "items": items},
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
