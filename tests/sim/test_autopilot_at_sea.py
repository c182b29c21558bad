"""The companion flying the simulated boat, in each sea state the simulator offers."""

from __future__ import annotations

import pytest

from autopilot_bridge.link import open_link
from companion.geo import distance_bearing
from mission.items import MissionType
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl
from tests.sitl.missions import lawnmower
from tests.sitl.sim_process import free_udp_port


@pytest.mark.parametrize("scenario", ["calm", "lake", "river", "choppy"])
def test_flies_a_survey_and_keeps_station_at_the_end(scenario: str) -> None:
    sitl = Sitl(1, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=2, speedup=0.0,
                scenario=SCENARIOS[scenario])
    ap = sitl.boats[0].autopilot
    plan = lawnmower(16)
    ap.missions.replace(MissionType.MISSION, plan)
    ap.mission_replaced(MissionType.MISSION)
    sitl.run(3.0)
    assert ap.arm().accepted and ap.start_mission().accepted
    while not ap.executor.finished and sitl.world.time_s < 300.0:
        sitl.run(5.0)
    assert ap.executor.finished, f"stuck at item {ap.executor.current}"
    sitl.run(60.0)  # a minute on station, in the current and the wind
    last = plan[-1]
    dist, _ = distance_bearing(*ap.nav.position(), last.x / 1e7, last.y / 1e7)
    assert dist < 2.0 + 1.0
    sitl.close()
