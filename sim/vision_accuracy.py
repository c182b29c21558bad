"""Vision accuracy against the simulator's ground truth, by range bin.

Views are staged (`sim.vision_cli.staged_frame`): the target at a range drawn in each
bin, a bearing across the field of view and an approach angle all round, in a named sea
state. They are recorded (`record_views`: PNG frames, lossless, and their ground truth,
as `corral sim --record` writes them) and scored from the recording (`load_views`,
`score_views`). On each view:
- the detector runs on the whole frame (no prior), and is judged by the intersection
  over union of its box with the true box (≥ 0.5 is a hit, the usual object-detection
  rule); a view counts towards recall when the target's artwork faces the camera within
  60° (bow-on the hull carries none, so no artwork detector can see it);
- the tracker starts on the true box and follows the target over `TRACK_FRAMES`
  frames while both boats move; each frame is judged the same way;
- centroid error is against the projected true centre (px), range error against the
  true range (%), for hits only; range is judged only for boxes the frame does not cut
  (below about 1 m the waterline is under the frame's bottom edge).
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from companion.camera import CameraConfig
from companion.vision.detector import Detector
from companion.vision.hull import Box
from companion.vision.pipeline import range_from_box
from companion.vision.scale_table import ScaleTable
from companion.vision.tracker import HueTracker
from sim.camera import CameraFrame, CameraSpec, TargetTruth
from sim.vision_cli import DEFAULT_SPEC, staged_frame
from sim.world import SimBoards

RANGE_BINS_M = ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0))
SCENARIOS = ("calm", "river", "choppy")
TRACK_FRAMES = 5
HIT_IOU = 0.5
ARTWORK_FACING_COS = 0.5
"""cos 60°: the artwork's face must look at the camera within 60° to count as visible."""


def iou(a: Box, b: Box) -> float:
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def artwork_faces_camera(approach_rad: float) -> bool:
    """Seen from `approach_rad` (0 astern, π bow-on): a side (|sin|) or the transom (cos)."""
    return max(abs(math.sin(approach_rad)), math.cos(approach_rad)) >= ARTWORK_FACING_COS


@dataclass
class BinScore:
    """Counts and errors for one range bin."""

    detect_found: int = 0
    detect_hits: int = 0
    detect_visible: int = 0
    track_reported: int = 0
    track_hits: int = 0
    track_visible: int = 0
    centroid_err_px: list[float] = field(default_factory=list)
    centroid_err_rel: list[float] = field(default_factory=list)
    """Centroid error over the true box's width."""
    range_err_pct: list[float] = field(default_factory=list)

    @property
    def detect_precision(self) -> float:
        return self.detect_hits / self.detect_found if self.detect_found else math.nan

    @property
    def detect_recall(self) -> float:
        return self.detect_hits / self.detect_visible if self.detect_visible else math.nan

    @property
    def track_precision(self) -> float:
        return self.track_hits / self.track_reported if self.track_reported else math.nan

    @property
    def track_recall(self) -> float:
        return self.track_hits / self.track_visible if self.track_visible else math.nan

    @property
    def centroid_median_px(self) -> float:
        return statistics.median(self.centroid_err_px) if self.centroid_err_px else math.nan

    @property
    def centroid_median_rel(self) -> float:
        return statistics.median(self.centroid_err_rel) if self.centroid_err_rel else math.nan

    @property
    def range_median_pct(self) -> float:
        return statistics.median(self.range_err_pct) if self.range_err_pct else math.nan


def _errors(score: BinScore, box: Box, truth: TargetTruth, table: ScaleTable,
            spec: CameraSpec) -> None:
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    err_px = math.hypot(cx - truth.centroid_px[0], cy - truth.centroid_px[1])
    score.centroid_err_px.append(err_px)
    score.centroid_err_rel.append(err_px / max(1, truth.bbox_px[2] - truth.bbox_px[0]))
    r = range_from_box(box, table, CameraConfig(
        spec.width_px, spec.height_px, spec.hfov_deg, spec.rate_hz, spec.mount_forward_m,
        spec.mount_height_m, spec.tilt_down_deg))
    if r is not None:
        score.range_err_pct.append(100.0 * abs(r - truth.range_m) / truth.range_m)


@dataclass
class View:
    """One staged view: its frames (the first for the detector, all for the tracker)."""

    scenario: str
    bin_m: tuple[float, float]
    approach_rad: float
    frames: list[CameraFrame]


def stage_views(views_per_bin: int = 3, scenarios: Sequence[str] = SCENARIOS, seed: int = 7,
                spec: CameraSpec = DEFAULT_SPEC,
                bins: Sequence[tuple[float, float]] = RANGE_BINS_M) -> Iterator[View]:
    """The views, drawn from `seed`: range in each bin, bearing across the field of view,
    approach all round; then `TRACK_FRAMES` more frames while both boats move."""
    rng = np.random.default_rng(seed)
    half_fov = math.radians(spec.hfov_deg) / 2
    for scenario in scenarios:
        for lo, hi in bins:
            for _ in range(views_per_bin):
                r = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
                # across the field of view, keeping the hull's centre inside it
                bearing = float(rng.uniform(-0.8, 0.8)) * half_fov
                approach = float(rng.uniform(-math.pi, math.pi))
                if r < 1.0:  # nearer than 1 m only a broadside fits in front of the lens
                    approach = math.copysign(float(rng.uniform(0.35, 0.65)) * math.pi, approach)
                stage = staged_frame(r, bearing, approach, scenario, int(rng.integers(1 << 30)),
                                     spec)
                frames = [stage.frame]
                SimBoards(stage.world.boats[1]).command_thrusters(*rng.uniform(-0.4, 0.6, 2))
                SimBoards(stage.world.boats[0]).command_thrusters(*rng.uniform(-0.2, 0.3, 2))
                for _ in range(TRACK_FRAMES):
                    while True:
                        stage.world.step()
                        if stage.camera.due():
                            break
                    frames.append(stage.camera.render())
                yield View(scenario, (lo, hi), approach, frames)


def record_views(views: Iterator[View], directory: Path) -> int:
    """Write the views as `corral sim --record` does (frames.jsonl and boat-1/*.png, with
    each line's view, sea state, bin and approach added); the number of views."""
    directory.mkdir(parents=True, exist_ok=True)
    count = 0
    with open(directory / "views.jsonl", "w", encoding="utf-8") as index:
        for n, view in enumerate(views):
            files = []
            for k, frame in enumerate(view.frames):
                rel = Path("boat-1") / f"{n:04d}-{k}.png"
                (directory / rel).parent.mkdir(exist_ok=True)
                cv2.imwrite(str(directory / rel), frame.image)  # PNG: lossless
                files.append({"t": frame.time_s, "file": str(rel),
                              "targets": [{**asdict(t), "bbox_px": list(t.bbox_px),
                                           "centroid_px": list(t.centroid_px),
                                           "occluded_by": list(t.occluded_by)}
                                          for t in frame.targets]})
            index.write(json.dumps({"view": n, "scenario": view.scenario,
                                    "bin_m": list(view.bin_m),
                                    "approach_rad": view.approach_rad,
                                    "frames": files}) + "\n")
            count += 1
    return count


def load_views(directory: Path) -> Iterator[View]:
    """The views `record_views` wrote, frames read back from their files."""
    with open(directory / "views.jsonl", encoding="utf-8") as index:
        for line in index:
            v = json.loads(line)
            frames = []
            for f in v["frames"]:
                image = cv2.imread(str(directory / f["file"]))
                if image is None:
                    raise ValueError(f"{directory / f['file']}: missing or unreadable frame")
                targets = [TargetTruth(t["boat_index"], tuple(t["bbox_px"]),
                                       tuple(t["centroid_px"]), t["range_m"], t["bearing_rad"],
                                       t["injected_error_px"], tuple(t["occluded_by"]))
                           for t in f["targets"]]
                frames.append(CameraFrame(f["t"], 0, image, targets))
            yield View(v["scenario"], (v["bin_m"][0], v["bin_m"][1]), v["approach_rad"],
                       frames)


def score_views(views: Iterable[View], detector: Detector, table: ScaleTable,
                decoy: Detector | None = None,
                spec: CameraSpec = DEFAULT_SPEC) -> dict[tuple[float, float], BinScore]:
    """Scores by range bin. `decoy` is the same detector built for another boat's
    artwork: whatever it finds on these frames is a false detection, against precision."""
    scores: dict[tuple[float, float], BinScore] = {}
    for view in views:
        _score_view(view, detector, table, scores.setdefault(view.bin_m, BinScore()), spec,
                    decoy)
    return dict(sorted(scores.items()))


def evaluate(detector: Detector, table: ScaleTable, views_per_bin: int = 3,
             scenarios: Sequence[str] = SCENARIOS, seed: int = 7,
             spec: CameraSpec = DEFAULT_SPEC,
             bins: Sequence[tuple[float, float]] = RANGE_BINS_M,
             decoy: Detector | None = None) -> dict[tuple[float, float], BinScore]:
    """Stage the views and score them at once (no recording)."""
    return score_views(stage_views(views_per_bin, scenarios, seed, spec, bins), detector,
                       table, decoy, spec)


def _truth(frame: CameraFrame) -> TargetTruth | None:
    return next((t for t in frame.targets if t.boat_index == 1), None)


def _score_view(view: View, detector: Detector, table: ScaleTable, score: BinScore,
                spec: CameraSpec, decoy: Detector | None) -> None:
    frame = view.frames[0]
    truth = _truth(frame)
    if truth is None:
        return
    found = detector.detect(frame.image)
    if found is not None:
        score.detect_found += 1
    if decoy is not None and decoy.detect(frame.image) is not None:
        score.detect_found += 1  # never a hit: that boat is not in the picture
    if artwork_faces_camera(view.approach_rad):
        score.detect_visible += 1
    if found is not None and iou(found.box_px, truth.bbox_px) >= HIT_IOU:
        score.detect_hits += 1
        _errors(score, found.box_px, truth, table, spec)
    # The tracker from the true box, over the frames in which both boats move.
    tracker = HueTracker()
    if not tracker.start(frame.image, truth.bbox_px):
        return
    for frame in view.frames[1:]:
        truth = _truth(frame)
        result = tracker.update(frame.image) if tracker.tracking else None
        if truth is not None:
            score.track_visible += 1
        if result is None or result.lost:
            continue
        score.track_reported += 1
        if truth is not None and iou(result.box_px, truth.bbox_px) >= HIT_IOU:
            score.track_hits += 1
            _errors(score, result.box_px, truth, table, spec)


def format_table(title: str, scores: dict[tuple[float, float], BinScore]) -> str:
    lines = [title, "| range m | det P | det R | trk P | trk R | centroid px (median) | "
             "centroid / box width | range err % (median) | views / track frames |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (lo, hi), s in scores.items():
        lines.append(f"| {lo:g}–{hi:g} | {s.detect_precision:.2f} | {s.detect_recall:.2f} | "
                     f"{s.track_precision:.2f} | {s.track_recall:.2f} | "
                     f"{s.centroid_median_px:.1f} | {s.centroid_median_rel:.2f} | "
                     f"{s.range_median_pct:.1f} | "
                     f"{s.detect_visible}/{s.track_visible} |")
    return "\n".join(lines)
