"""`deploy` step by step against `corral sim`: a hand-made plan (the contract's missions
for boats 0..N-1, written here without the planner) goes up, comes back identical, the
boats sail to their stations and wait, and the chain start is taken (when the boats'
executor runs the chain steps) or refused, and then every boat is stopped in LOITER."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from mission import chain
from mission.items import item
from mission.station.deploy import deploy
from mission.station.fleet import chain_status_decoded
from mission.station.planning import StationPlan
from tests.station.conftest import ORIGIN, Rig

G = M.MAV_FRAME_GLOBAL_INT


def _at(north_m: float, east_m: float) -> tuple[int, int]:
    lat, lon = ORIGIN.to_lat_lon(north_m, east_m)
    return round(lat * 1e7), round(lon * 1e7)


def hand_plan() -> StationPlan:
    """Three boats, stations 10 m north of where they start; only the first steps."""
    missions, stations = {}, {}
    for sid in (1, 2, 3):
        x, y = _at(10.0, 6.0 * (sid - 1))
        stations[sid] = (x / 1e7, y / 1e7)
        missions[sid] = [
            item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1),
            item(1, G, M.MAV_CMD_NAV_WAYPOINT, 0, 2, 0, math.nan, x, y),
            item(2, M.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 1, 0),
            item(3, G, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, x, y),
        ]
    return StationPlan(1, 10.0, [1, 2, 3], stations, missions, [])


def test_deploy_takes_the_fleet_to_its_stations_and_starts_or_stops_it(rig3: Rig) -> None:
    st = rig3.station
    plan = hand_plan()
    d = deploy(st, plan, discover_timeout_s=30.0, on_station_timeout_s=120.0)
    assert d.identical and d.steps[:5] == ["discovered", "uploaded", "verified", "armed",
                                           "auto"], (d.failure, rig3.sim.log()[-2000:])
    assert "on station" in d.steps, d.failure
    # On station means where the plan put them, by their own reports.
    for sid, (lat, lon) in plan.stations.items():
        b = st.fleet.boats[sid]
        n, e = ORIGIN.to_ne_m(b.lat_deg, b.lon_deg)
        n0, e0 = ORIGIN.to_ne_m(lat, lon)
        assert math.hypot(n - n0, e - e0) < 6.0
    if chain_status_decoded():
        assert d.started, d.failure
    else:  # today's executor refuses the start: the station says so and stops everyone
        assert not d.started and "formation start" in d.failure
        assert st.run_until(lambda: all(b.mode == "LOITER" for b in st.fleet.boats.values()),
                            10.0)
