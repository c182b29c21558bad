"""SITL: simulated boats, each running the full companion stack as a MAVLink vehicle.

This is the composition root for simulation: the world, one `Autopilot` per boat
on the simulator's boards, one `MavlinkVehicle` per boat, and one router over the
links. The lock-step loop advances the world by its fixed dt, steps every
autopilot on the simulated clock, then serves the links until the next tick is
due on the wall clock (`speedup` × real time; 0 = as fast as possible).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from autopilot_bridge.link import Link, open_link
from autopilot_bridge.router import Router
from autopilot_bridge.tlog import TelemetryLog
from autopilot_bridge.vehicle import MavlinkVehicle
from companion.autopilot import Autopilot
from companion.camera import CameraConfig
from companion.clock import WallClock
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.camera import Camera, CameraSpec
from sim.fleet import ContactSensor
from sim.recorder import Recorder
from sim.scenarios import SCENARIOS, Scenario
from sim.world import SimBoards, World, WorldSpec

BOAT_SPACING_M = 6.0
BURST_BUDGET_S = 0.005  # at speedup 0, how long I/O may hold the world during a transfer


@dataclass
class SitlBoat:
    autopilot: Autopilot
    vehicle: MavlinkVehicle
    state_dir: Path | None


class Sitl:
    def __init__(self, boats: int, links: list[Link], seed: int = 0, speedup: float = 1.0,
                 state_dir: Path | None = None, tlog_path: Path | None = None,
                 scenario: Scenario = SCENARIOS["lake"], cameras: bool = False,
                 record_dir: Path | None = None) -> None:
        """`cameras` renders each boat's camera when a frame is due; `record_dir` implies it."""
        if boats < 1:
            raise ValueError("need at least one boat")
        if speedup < 0:
            raise ValueError("speedup must be >= 0")
        self.speedup = speedup
        self.scenario = scenario
        self.world = World(WorldSpec(environment=scenario.environment), seed=seed)
        self.wall = WallClock()
        self.router = Router(links, self.wall, TelemetryLog(tlog_path) if tlog_path else None)
        self.boats: list[SitlBoat] = []
        defs = all_params()
        for i in range(boats):
            # Boats start in a line abreast, heading north.
            sim_boat = self.world.add_boat(0.0, i * BOAT_SPACING_M, 0.0)
            boat_dir = state_dir / f"boat-{i + 1}" if state_dir else None
            params = ParamStore(defs, boat_dir / "params.parm" if boat_dir else None)
            params.set("SYSID_THISMAV", i + 1)  # the contract of `corral sim`: ids 1..N
            missions = MissionStore(boat_dir / "missions.json" if boat_dir else None)
            ap = Autopilot(params, SimBoards(sim_boat), self.world.clock, missions,
                           home_is_item_zero=params.get("MAV_AUTOPILOT") == 3)
            vehicle = MavlinkVehicle(ap, self.router, self.wall)
            self.boats.append(SitlBoat(ap, vehicle, boat_dir))
        self.contacts = ContactSensor(self.world)
        self.cameras: list[Camera] = []
        if cameras or record_dir is not None:
            for sim_boat, b in zip(self.world.boats, self.boats, strict=True):
                spec = camera_spec(CameraConfig.from_params(b.autopilot.params))
                self.cameras.append(Camera(self.world, sim_boat, spec, scenario.image_noise_px))
        self.recorder = None
        if record_dir is not None:
            meta = {"scenario": scenario.name, "seed": seed, "boats": boats,
                    "origin_lat_lon_deg": [self.world.spec.origin_lat_deg,
                                           self.world.spec.origin_lon_deg],
                    "dt_s": self.world.spec.dt_s,
                    "camera": self.cameras[0].spec.__dict__ if self.cameras else None}
            self.recorder = Recorder(record_dir, self.world, self.contacts, meta)
        self.frames_rendered = 0
        self._stop = False

    def stop(self) -> None:
        self._stop = True

    def step(self) -> None:
        """One lock-step tick: physics, then every autopilot."""
        self.world.step()
        for b in self.boats:
            b.autopilot.step()
        for camera in self.cameras:
            if camera.due():
                frame = camera.render()
                self.frames_rendered += 1
                if self.recorder:
                    self.recorder.frame(frame)
        if self.recorder:
            self.recorder.tick()

    def serve(self, timeout_s: float) -> int:
        handled = self.router.poll(timeout_s)
        for b in self.boats:
            b.vehicle.update()
        return handled

    def run(self, duration_s: float | None = None,
            on_tick: Callable[[Sitl], None] | None = None) -> None:
        """Run until `stop()` or `duration_s` of simulated time."""
        dt = self.world.spec.dt_s
        next_wall = self.wall.now_s()
        end = math.inf if duration_s is None else self.world.time_s + duration_s
        while not self._stop and self.world.time_s < end - 1e-9:
            self.step()
            if on_tick:
                on_tick(self)
            if self.speedup == 0:
                self._serve_burst()
                continue
            next_wall += dt / self.speedup
            now = self.wall.now_s()
            if now - next_wall > 0.5:  # far behind (slow machine): don't try to catch up
                next_wall = now
            while True:
                self.serve(next_wall - self.wall.now_s())
                if self.wall.now_s() >= next_wall:
                    break
        self.router.tlog and self.router.tlog.flush()

    def _serve_burst(self) -> None:
        """As fast as possible, but let a bulk transfer run at link speed, not tick speed."""
        deadline = self.wall.now_s() + BURST_BUDGET_S
        handled = self.serve(0.0)
        while (handled or any(b.vehicle.busy for b in self.boats)) and \
                self.wall.now_s() < deadline:
            handled = self.serve(0.0005)

    def close(self) -> None:
        self.router.close()
        if self.recorder:
            self.recorder.close()


def camera_spec(config: CameraConfig) -> CameraSpec:
    """The simulated camera the boat's camera parameters describe."""
    return CameraSpec(width_px=config.width_px, height_px=config.height_px,
                      hfov_deg=config.hfov_deg, rate_hz=config.rate_hz,
                      mount_forward_m=config.mount_forward_m,
                      mount_height_m=config.mount_height_m, tilt_down_deg=config.tilt_down_deg)


def open_links(urls: list[str]) -> list[Link]:
    links: list[Link] = []
    try:
        for url in urls:
            links.append(open_link(url))
    except Exception:
        for link in links:
            link.close()
        raise
    return links
