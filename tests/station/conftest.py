"""The station against real `corral sim` processes on loopback, optionally behind the link
emulator (a bad radio)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from companion.geo import LocalFrame
from mission import chain
from mission.items import MissionItem, item
from mission.station.link import FleetLink
from mission.station.station import Station
from sim.link_emulator import ImpairmentSpec, LinkEmulator
from sim.world import DEFAULT_ORIGIN
from tests.sitl.sim_process import SimProcess, free_udp_port

G = M.MAV_FRAME_GLOBAL_INT
ORIGIN = LocalFrame(*DEFAULT_ORIGIN)  # where `corral sim` puts its boats


def hand_mission(sid: int, north_m: float, east_m: float) -> list[MissionItem]:
    """A boat's first steps, by hand: to a way-point, wait for the start, keep station.
    Float params the wire carries exactly and one that it does not (0.4 m/s)."""
    lat, lon = ORIGIN.to_lat_lon(north_m, east_m)
    x, y = round(lat * 1e7), round(lon * 1e7)
    return [
        item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.4, -1),
        item(1, G, M.MAV_CMD_NAV_WAYPOINT, 0, 2, 0, math.nan, x, y),
        item(2, M.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 1, 0),
        item(3, G, M.MAV_CMD_NAV_WAYPOINT, 0, 2, 0, math.nan, x + 10 * sid, y),
        item(4, G, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, x, y),
    ]


class Rig:
    def __init__(self, tmp: Path, boats: int, loss: float = 0.0, seed: int = 3,
                 speedup: float = 4.0) -> None:
        self.gcs_port = free_udp_port()
        self.emulator = None
        port = self.gcs_port
        if loss > 0:
            spec = ImpairmentSpec(loss=loss, duplicate=0.02, reorder=0.02, jitter_s=0.01)
            self.emulator = LinkEmulator(self.gcs_port, spec, spec, seed, WallClock()).start()
            port = self.emulator.vehicle_port
        self.sim = SimProcess(tmp / "state", port, boats=boats, speedup=speedup).start()
        self.station = Station(FleetLink(f"udpin:127.0.0.1:{self.gcs_port}"))

    def close(self) -> None:
        self.station.close()
        self.sim.stop()
        if self.emulator is not None:
            self.emulator.stop()


@pytest.fixture
def rig3(tmp_path: Path) -> Iterator[Rig]:
    r = Rig(tmp_path, 3)
    yield r
    r.close()


@pytest.fixture
def lossy_rig3(tmp_path: Path) -> Iterator[Rig]:
    r = Rig(tmp_path, 3, loss=0.2)
    yield r
    r.close()
