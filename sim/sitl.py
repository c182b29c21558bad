"""SITL: simulated boats, each running the full companion stack as a MAVLink vehicle.

The composition root for simulation: the world, one boat stack (`companion.runtime.Boat`)
per simulated hull, and the one runner (`companion.runtime.Runner`) that `corral run`
uses too, here in lock-step: the world is the runner's plant and advances the control
clock by its fixed dt each tick.
"""

from __future__ import annotations

import functools
import json
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from autopilot_bridge.link import Link, open_link
from autopilot_bridge.router import Router
from autopilot_bridge.tlog import TelemetryLog
from companion.boards import ContactReading
from companion.camera import CameraConfig
from companion.clock import WallClock
from companion.runtime import (
    SLOW_WORK_LATENCY_S,
    Boat,
    Runner,
    attach_camera,
    build_boat,
    close_camera,
)
from companion.video_stream import StreamBind
from companion.worker import LockstepWorker, ThreadWorker
from sim.camera import Camera, CameraSpec, marker_image
from sim.fleet import ContactSensor
from sim.formation import Formation, start_pose
from sim.frame_source import SimFrameSource
from sim.recorder import Recorder
from sim.scenarios import SCENARIOS, Scenario
from sim.sensors import SensorSpec
from sim.world import SimBoards, World, WorldSpec
from sim.world_file import WorldFile

if TYPE_CHECKING:
    from companion.vision.reference import ReferenceImage

BOAT_SPACING_M = 6.0


class Sitl:
    def __init__(self, boats: int, links: list[Link], seed: int = 0, speedup: float = 1.0,
                 state_dir: Path | None = None, tlog_path: Path | None = None,
                 scenario: Scenario = SCENARIOS["lake"], cameras: bool = False,
                 record_dir: Path | None = None, can_bus: bool = False,
                 signing_key: Path | None = None, vision: bool = False,
                 detector_latency_s: float | None = SLOW_WORK_LATENCY_S,
                 track_latency_s: float = 0.0,
                 gps_outages_per_h: float | None = None,
                 world_file: WorldFile | None = None,
                 camera_stream: StreamBind | None = None,
                 vision_on_demand: bool = False,
                 gps_spec: SensorSpec | None = None, record_frames: bool = True) -> None:
        """`cameras` renders each boat's camera when a frame is due; `record_dir` implies it
        unless `record_frames` is False, which keeps the recording to the ground-truth logs
        (an 8-boat `corral demo` without vision wrote 11 GB of frames in 7 minutes).
        `can_bus` puts each boat's boards on a CAN bus as DroneCAN nodes (`sim.can_nodes`),
        so the companion reads them through its CAN driver, as on a boat. `signing_key`: one
        fixed key file for every boat (else each boat's own store).

        `vision` (implies cameras) runs the companion's vision on each boat's frames,
        looking for the next boat (boat i for boat i + 1's marker, the last for the
        first's) until a dock names its partner (system id = index + 1), whose marker
        it then looks for. The detector's results come `detector_latency_s` of simulated time after
        its frame (the paper's 1 s, or a current board's 0.3 s), or at None after its real
        run time on a worker thread; tracker reports `track_latency_s` after theirs.
        `gps_outages_per_h` overrides the receivers' random outage rate (0: none);
        `gps_spec` the sensors (`GPS_CLASSES`: the standard receiver or an RTK one).
        `world_file` (`corral sim --world`) places the boats, their boom reels and the
        spill's oil (`sim.formation`); its origin is the world's. `camera_stream` (with
        `vision`) serves each boat's annotated view as MJPEG and announces it over MAVLink
        (`companion.runtime.attach_camera`): port 0 lets each boat pick a free port, any
        other port P puts boat i on P + i - 1. `vision_on_demand` renders a boat's camera
        only while it docks, a snapshot is asked for or a stream client watches: a fleet
        whose boats mostly wait costs a few cameras, not one per boat (`_camera_wanted`)."""
        if boats < 1:
            raise ValueError("need at least one boat")
        if world_file is not None and len(world_file.boats) != boats:
            raise ValueError(f"{boats} boats, but the world file places "
                             f"{len(world_file.boats)}")
        self.scenario = scenario
        self.vision_on_demand = vision_on_demand
        self.world = World(WorldSpec(environment=scenario.environment) if world_file is None
                           else WorldSpec(world_file.origin_lat_deg, world_file.origin_lon_deg,
                                          scenario.environment), seed=seed)
        self.wall = WallClock()
        self.router = Router(links, self.wall, TelemetryLog(tlog_path) if tlog_path else None)
        self.boats: list[Boat] = []
        self.can = None
        if can_bus:
            from sim.can_nodes import SitlCan  # loads the DSDL: only when asked for

            self.can = SitlCan(self.world, seed, tlog_path)
        sensors = gps_spec if gps_spec is not None else SensorSpec()
        if gps_outages_per_h is not None:
            sensors = replace(sensors, gps_outage_rate_per_h=gps_outages_per_h)
        for i in range(boats):
            # Boats start in a line abreast, heading north, or where the world file says.
            north, east, heading = ((0.0, i * BOAT_SPACING_M, 0.0) if world_file is None
                                    else start_pose(self.world, world_file.boats[i]))
            sim_boat = self.world.add_boat(north, east, heading, sensors=sensors)
            boat_dir = state_dir / f"boat-{i + 1}" if state_dir else None
            boards = self.can.wire(sim_boat) if self.can else SimBoards(sim_boat)
            self.boats.append(build_boat(boards, self.world.clock, self.router,
                                         self.wall, boat_dir, system_id=i + 1,
                                         signing_key=signing_key))
            if self.can:
                self.can.configure(self.boats[-1])
        self.contacts = ContactSensor(self.world)
        self.formation = None if world_file is None else Formation.from_file(
            self.world, self.contacts, world_file, self.world._spawn_rng())
        for b in self.boats:  # each hull's contact switch, read through the boards seam
            if isinstance(b.autopilot.boards, SimBoards):
                index = b.autopilot.boards.boat.index
                b.autopilot.boards.contact = (
                    ContactSwitch(self.world, self.contacts, index) if self.formation is None
                    else LatchSwitch(self.world, self.formation, index))
        self.cameras: list[Camera] = []
        self.record_frames = record_frames
        if cameras or vision or (record_dir is not None and record_frames):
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
            if world_file is not None:
                meta["world"] = json.loads(world_file.to_json())
            self.recorder = Recorder(record_dir, self.world, self.contacts, meta,
                                     self.formation)
        self.frames_rendered = 0
        worker = None
        if vision and detector_latency_s is None:
            worker = ThreadWorker(self.world.clock, depth=boats)
        elif vision:  # one detection in flight per boat, as if each had its own computer
            worker = LockstepWorker(self.world.clock, detector_latency_s, depth=boats)
        self.runner = Runner(self.router, self.boats, self.world.clock, speedup=speedup,
                             plant=self.can.plant if self.can else self.world,
                             wall=self.wall, tick_s=self.world.spec.dt_s,
                             on_tick=self._sense_and_record, worker=worker)
        self.frame_sources: list[SimFrameSource] = []
        if vision:
            self._start_vision(state_dir, track_latency_s)
            if camera_stream is not None:
                try:
                    for i, boat in enumerate(self.boats):
                        attach_camera(boat, replace(camera_stream, port=camera_stream.port + i
                                                    if camera_stream.port else 0))
                except ValueError:  # a port taken: no server left behind
                    for boat in self.boats:
                        close_camera(boat)
                    raise

    @property
    def speedup(self) -> float:
        return self.runner.speedup

    def stop(self) -> None:
        self.runner.stop()

    def step(self) -> None:
        """One lock-step tick: physics, every autopilot, then cameras and the recorder."""
        self.runner.step()

    def _start_vision(self, state_dir: Path | None, track_latency_s: float) -> None:
        from companion.vision.detector import FastSiftDetector
        from companion.vision.pipeline import VisionPipeline
        from companion.vision.reference import ReferenceImage
        from companion.vision.scale_table import DEFAULT_TABLE, ScaleTable
        from companion.vision.targets import TargetMarkers

        table = ScaleTable.load(DEFAULT_TABLE)
        n = len(self.boats)
        for i, boat in enumerate(self.boats):
            source = SimFrameSource()
            self.frame_sources.append(source)
            target = (i + 1) % n
            reference = ReferenceImage.from_array(marker_image(target), f"boat {target} marker")
            snapshots = state_dir / f"boat-{i + 1}" / "vision" if state_dir else None
            boat.autopilot.vision = VisionPipeline(
                source, FastSiftDetector(reference), CameraConfig.from_params(
                    boat.autopilot.params), table, self.runner.submit, self.world.clock,
                snapshots, track_latency_s=track_latency_s,
                targets=TargetMarkers(functools.partial(_marker_of, n), FastSiftDetector),
                aimed_at=target + 1)

    def _camera_wanted(self, i: int) -> bool:
        """With `vision_on_demand`: boat i docks (DOCK, or a chain step in AUTO), has a
        snapshot asked for, or a stream client watching (the recorder then records only
        the frames rendered)."""
        if not self.vision_on_demand:
            return True
        boat = self.boats[i]
        ap, camera = boat.autopilot, boat.vehicle.camera
        return (ap.active_dock() is not None
                or (ap.vision is not None and ap.vision.snapshot_pending)
                or (camera is not None and camera.server.clients > 0))

    def _sense_and_record(self) -> None:
        for i, camera in enumerate(self.cameras):
            vision = self.boats[i].autopilot.vision
            snapshot = self.vision_on_demand and vision is not None and vision.snapshot_pending
            # (A snapshot of a camera rendered on demand is taken now, not of a stale frame.)
            if (camera.due() or snapshot) and self._camera_wanted(i):
                frame = camera.render()
                self.frames_rendered += 1
                if self.frame_sources:
                    self.frame_sources[i].push(frame)
                if self.recorder and self.record_frames:
                    self.recorder.frame(frame)
        for boat in self.boats:
            if boat.autopilot.vision is not None:
                boat.autopilot.vision.step()
        if self.recorder:
            self.recorder.tick()

    def serve(self, timeout_s: float) -> int:
        return self.runner.serve(timeout_s)

    def run(self, duration_s: float | None = None) -> None:
        """Run until `stop()` or `duration_s` of simulated time."""
        self.runner.run(duration_s)

    def close(self) -> None:
        for boat in self.boats:
            close_camera(boat)
        self.runner.worker.close()
        self.router.close()
        if self.can:
            self.can.close()
        if self.recorder:
            self.recorder.close()


class ContactSwitch:
    """One hull's contact switch on the simulator's contact sensor, latched between reads
    (`SimBoards.contact`): a boat that bumps and bounces off between two reads touched."""

    def __init__(self, world: World, contacts: ContactSensor, boat_index: int) -> None:
        self.world = world
        self.contacts = contacts
        self.boat_index = boat_index
        self._last_read_s = world.time_s

    def __call__(self) -> ContactReading:
        now = self.world.time_s
        touching = self.contacts.touching_any(self.boat_index, since_s=self._last_read_s)
        self._last_read_s = now
        return ContactReading(now, touching)


class LatchSwitch:
    """With booms in the water (`--world`), what a boat's dock sensor reads is its latch:
    closed for `HOLD_S` after a latch that made a boom with this boat as docker or target.
    A bump the latch refused (too fast, a bow already holding a boom, the wrong boat)
    leaves it open, so the docker does not take a refused contact for a dock."""

    HOLD_S = 0.5  # longer than the slowest reader's period (the 20 Hz servo loop)

    def __init__(self, world: World, formation: Formation, boat_index: int) -> None:
        self.world = world
        self.formation = formation
        self.boat_index = boat_index

    def __call__(self) -> ContactReading:
        now = self.world.time_s
        latched = False
        for latch in reversed(self.formation.latches):
            if now - latch.time_s > self.HOLD_S:
                break
            if latch.giver is not None and self.boat_index in (latch.docker, latch.target):
                latched = True
                break
        return ContactReading(now, latched)


def _marker_of(boats: int, system_id: int) -> ReferenceImage | None:
    """The reference of system `system_id`'s marker (boat index = system id - 1)."""
    from companion.vision.reference import ReferenceImage

    if not 1 <= system_id <= boats:
        return None
    return ReferenceImage.from_array(marker_image(system_id - 1),
                                     f"boat {system_id - 1} marker")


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
