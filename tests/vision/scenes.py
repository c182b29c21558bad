"""Scripted scenes for the vision tests: boats moved along set paths, the camera's real
frames, and the companion's vision run by the real `Runner` with a lock-step worker.

Truth is the simulator's: where each boat's hull projects in each frame
(`sim.camera.TargetTruth`), computed from the poses we script, never from the pipeline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot_bridge.router import Router
from companion.camera import CameraConfig
from companion.clock import WallClock
from companion.runtime import Runner
from companion.vision.detector import FastSiftDetector
from companion.vision.pipeline import TargetReport, VisionPipeline
from companion.vision.reference import ReferenceImage
from companion.vision.scale_table import DEFAULT_TABLE, ScaleTable
from companion.worker import LockstepWorker
from sim.camera import Camera, CameraSpec, TargetTruth, marker_image
from sim.environment import EnvironmentSpec
from sim.frame_source import SimFrameSource
from sim.world import SimBoat, World, WorldSpec

Path = Callable[[float], tuple[float, float, float]]
"""Time (s) → (north m, east m, heading rad)."""

SPEC = CameraSpec()
CAMERA = CameraConfig(SPEC.width_px, SPEC.height_px, SPEC.hfov_deg, SPEC.rate_hz,
                      SPEC.mount_forward_m, SPEC.mount_height_m, SPEC.tilt_down_deg)


@dataclass
class Sample:
    time_s: float
    report: TargetReport
    truths: dict[int, TargetTruth]
    """The true boxes of the frame the report came from, by boat index."""
    now: dict[int, TargetTruth]
    """The true boxes of the newest frame, by boat index."""


@dataclass
class Scene:
    world: World
    runner: Runner
    pipeline: VisionPipeline
    source: SimFrameSource
    paths: dict[int, Path]
    samples: list[Sample] = field(default_factory=list)
    _truth_by_time: dict[float, dict[int, TargetTruth]] = field(default_factory=dict)
    _now: dict[int, TargetTruth] = field(default_factory=dict)

    def run(self, duration_s: float) -> None:
        end = self.world.time_s + duration_s
        while self.world.time_s < end - 1e-9:
            self.runner.step()

    def _tick(self) -> None:
        pipeline, camera = self.pipeline, self._camera
        if camera.due():
            frame = camera.render()
            self.source.push(frame)
            self._now = {t.boat_index: t for t in frame.targets}
            self._truth_by_time[round(frame.time_s, 6)] = self._now
        pipeline.step()
        report = pipeline.report
        if report.capture_s > -math.inf:
            truths = self._truth_by_time.get(round(report.capture_s, 6), {})
            self.samples.append(Sample(self.world.time_s, report, truths, self._now))

    def _script(self, _dt: float) -> None:
        t = self.world.time_s
        for index, path in self.paths.items():
            place(self.world.boats[index], *path(t))


def place(boat: SimBoat, north_m: float, east_m: float, heading_rad: float) -> None:
    body = boat.hull.body
    body.position = (east_m, north_m)
    body.angle = math.pi / 2 - heading_rad
    body.velocity = (0.0, 0.0)
    body.angular_velocity = 0.0
    boat.hull.after_step = (0.0, 0.0, body.angle)


def scene(paths: dict[int, Path], target: int = 1, latency_s: float = 0.3,
          seed: int = 3, track_latency_s: float = 0.0) -> Scene:
    """Boat 0 (ours, the camera) and the others on `paths`; we look for `target`."""
    world = World(WorldSpec(environment=EnvironmentSpec()), seed=seed)
    for index in range(max(paths) + 1):
        world.add_boat(*paths[index](0.0))
    camera = Camera(world, world.boats[0], SPEC)
    worker = LockstepWorker(world.clock, latency_s)
    runner = Runner(Router([], WallClock()), [], world.clock, speedup=0.0, plant=world,
                    tick_s=world.spec.dt_s, worker=worker)
    source = SimFrameSource()
    reference = ReferenceImage.from_array(marker_image(target), f"boat {target}")
    pipeline = VisionPipeline(source, FastSiftDetector(reference), CAMERA,
                              ScaleTable.load(DEFAULT_TABLE), runner.submit, world.clock,
                              track_latency_s=track_latency_s)
    s = Scene(world, runner, pipeline, source, paths)
    s._camera = camera  # type: ignore[attr-defined]
    runner.on_tick = s._tick
    world.on_substep(before=s._script)
    return s


def still(north_m: float, east_m: float, heading_rad: float) -> Path:
    return lambda _t: (north_m, east_m, heading_rad)


def on_target(report: TargetReport, truth: TargetTruth | None, slack: float = 0.25) -> bool:
    """The report's centroid inside the target's true box, grown by `slack` of its size."""
    if truth is None or report.centroid_px is None:
        return False
    x0, y0, x1, y1 = truth.bbox_px
    dx, dy = slack * (x1 - x0), slack * (y1 - y0)
    u, v = report.centroid_px
    return x0 - dx <= u <= x1 + dx and y0 - dy <= v <= y1 + dy
