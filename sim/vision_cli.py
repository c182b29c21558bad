"""`corral vision`: build the scale table from simulated frames, or export a marker.

    corral vision calibrate [--out FILE] [--seed N] [--views N]
    corral vision reference --boat N FILE.png

`calibrate` places a target boat at known ranges (0.5–10 m), all round and across the
field of view, renders the camera, measures the hull box the tracker measures, and
writes the median on-axis height (h cos β, β the true bearing) per range as the scale
table (`companion.vision.scale_table`); boxes the frame cuts are left out.
`reference` writes boat N's printed marker, the artwork its detector matches.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from companion.vision.scale_table import DEFAULT_TABLE, ScaleTable
from companion.vision.tracker import HueTracker
from sim.camera import Camera, CameraFrame, CameraSpec, TargetTruth, marker_image
from sim.scenarios import SCENARIOS
from sim.world import World, WorldSpec

DEFAULT_SPEC = CameraSpec()
CALIBRATION_RANGES_M = tuple(float(r) for r in np.geomspace(0.6, 10.0, 18))


@dataclass
class Stage:
    world: World
    camera: Camera
    frame: CameraFrame
    truth: TargetTruth | None
    """The target's (boat 1's) truth in `frame`; None when it is out of view."""


def staged_frame(range_m: float, bearing_rad: float, approach_rad: float,
                 scenario: str = "calm", seed: int = 0, spec: CameraSpec = DEFAULT_SPEC,
                 settle_steps: int = 20) -> Stage:
    """Our boat at the origin heading north; the target `range_m` from the lens at
    `bearing_rad` (clockwise), heading so we see it from `approach_rad` (0: from astern,
    π: bow-on). The sea runs `settle_steps` steps first (waves roll and pitch both)."""
    world = World(WorldSpec(environment=SCENARIOS[scenario].environment), seed=seed)
    me = world.add_boat(0.0, 0.0, 0.0)
    north = spec.mount_forward_m + range_m * math.cos(bearing_rad)
    east = range_m * math.sin(bearing_rad)
    # seen from astern when the target heads along our line of sight to it
    world.add_boat(north, east, bearing_rad + approach_rad)
    camera = Camera(world, me, spec, SCENARIOS[scenario].image_noise_px)
    for _ in range(settle_steps):
        world.step()
    frame = camera.render()
    truth = next((t for t in frame.targets if t.boat_index == 1), None)
    return Stage(world, camera, frame, truth)


def measured_height_px(frame: CameraFrame, truth: TargetTruth) -> float | None:
    """The hull box the tracker measures, seeded at the true box."""
    tracker = HueTracker()
    if not tracker.start(frame.image, truth.bbox_px):
        return None
    result = tracker.update(frame.image)
    return None if result.lost else float(result.box_px[3] - result.box_px[1])


def calibration_views(views: int, rng: np.random.Generator,
                      hfov_deg: float) -> Iterator[tuple[float, float, float]]:
    half = math.radians(hfov_deg) / 2 * 0.8
    for r in CALIBRATION_RANGES_M:
        for _ in range(views):
            yield r, float(rng.uniform(-half, half)), float(rng.uniform(-math.pi, math.pi))


def calibrate(views: int = 8, seed: int = 0, spec: CameraSpec = DEFAULT_SPEC) -> ScaleTable:
    rng = np.random.default_rng(seed)
    by_range: dict[float, list[float]] = {}
    for r, bearing, approach in calibration_views(views, rng, spec.hfov_deg):
        stage = staged_frame(r, bearing, approach, "calm", int(rng.integers(1 << 30)), spec)
        frame, truth = stage.frame, stage.truth
        if truth is None or truth.bbox_px[1] <= 0 or truth.bbox_px[3] >= spec.height_px:
            continue  # cut by the frame's edge: its height says nothing about range
        h = measured_height_px(frame, truth)
        if h is not None:  # brought on-axis: the table is h cos β (pipeline.range_from_box)
            by_range.setdefault(r, []).append(h * math.cos(truth.bearing_rad))
    heights, ranges = [], []
    for r in sorted(by_range):
        h = statistics.median(by_range[r])
        if not heights or (h < heights[-1]):
            heights.append(h)
            ranges.append(r)
    return ScaleTable(tuple(heights), tuple(ranges))


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral vision", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    cal = sub.add_parser("calibrate", help="build the scale table from simulated frames")
    cal.add_argument("--out", type=Path, default=DEFAULT_TABLE)
    cal.add_argument("--seed", type=int, default=0)
    cal.add_argument("--views", type=int, default=8, help="views per range")
    ref = sub.add_parser("reference", help="write a boat's printed marker as an image")
    ref.add_argument("--boat", type=int, required=True, help="the boat's index (0-based)")
    ref.add_argument("path", type=Path)
    args = p.parse_args(argv)
    if args.action == "calibrate":
        table = calibrate(args.views, args.seed)
        table.save(args.out)
        print(f"corral vision: {len(table.range_m)} rows, {table.range_m[0]:.2f}–"
              f"{table.range_m[-1]:.2f} m, written to {args.out}")
        return 0
    if not cv2.imwrite(str(args.path), marker_image(args.boat)):
        print(f"corral vision: could not write {args.path}", file=sys.stderr)
        return 1
    return 0
