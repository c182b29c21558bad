"""The vision pipeline: frames in, a `TargetReport` out, the detector off the control loop.

Each control tick `step()` takes the newest frame, if any, and:
1. tracks on it (Switch A's TRACK: about a millisecond, in the loop);
2. when the worker is free, submits the detector on it through the runtime
   (`Runner.submit`): on a boat a thread, with its real latency; in SITL the
   `LockstepWorker`, with a profiled latency on the simulated clock;
3. when a detection comes back (stamped with its frame's capture time) hands it to
   Switch A, which starts, confirms or corrects the track.

What the controller reads is `report`: found or lost, pixel centroid and box, range from
the scale table, bearing from the camera model, and the capture time its age is counted
from. On request (`request_snapshot`) the next frame is written as a JPEG with the
detector's box in white and the tracker's in red, as in the paper's Fig. 10.
"""

from __future__ import annotations

import functools
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from companion.camera import CameraConfig
from companion.clock import Clock
from companion.frames import Frame, FrameSource
from companion.vision.bearing import camera_bearing_rad
from companion.vision.detector import Detection, Detector
from companion.vision.hull import Box
from companion.vision.scale_table import ScaleTable
from companion.vision.switch import State, SwitchA
from companion.vision.targets import TargetMarkers
from companion.vision.tracker import TrackResult
from companion.worker import Stamped

log = logging.getLogger(__name__)

Submit = Callable[[Callable[[], Any], float, Callable[[Stamped], None]], bool]
"""`Runner.submit`: a job, the capture time of its input, and where its result goes."""

WHITE, RED = (255, 255, 255), (0, 0, 255)
VERIFY_INTERVAL_S = 0.5
"""While tracking, how often the detector checks the track is on the right boat: the
paper's slow outer loop. Faster buys nothing the tracker does not give and costs the
CPU the control loop shares (measured in `corral bench --vision`)."""


@dataclass(frozen=True)
class TargetReport:
    """What the controller gets about the target, as of the frame captured at `capture_s`."""

    found: bool
    capture_s: float
    centroid_px: tuple[float, float] | None = None
    box_px: Box | None = None
    range_m: float | None = None
    bearing_rad: float | None = None
    """Clockwise from the camera's (the bow's) axis."""
    source: str = ""
    """"detector" or "tracker": which of Switch A's two gave it."""
    confidence: float = 0.0

    def age_s(self, now_s: float) -> float:
        """How old the measurement is at `now_s` (control clock)."""
        return now_s - self.capture_s


NOT_YET = TargetReport(False, float("-inf"))


def range_from_box(box: Box, table: ScaleTable, camera: CameraConfig) -> float | None:
    """Range (m) from the box's height by the scale table; None if the frame cuts the box
    (nearer than about 1 m its waterline is below the frame), which says nothing of range.

    A pinhole sees height h = f·H / z with z the depth along the axis: r cos β for a target
    at bearing β. The table holds the on-axis height at each range, so the box's height
    is brought on-axis, h cos β, before the look-up.
    """
    if box[1] <= 0 or box[3] >= camera.height_px or box[3] <= box[1]:
        return None
    beta = camera_bearing_rad((box[0] + box[2]) / 2, camera)
    return table.range_for((box[3] - box[1]) * math.cos(beta))


def frame_problem(image: object, camera: CameraConfig) -> str | None:
    """Why a frame cannot be used, or None. The tracker needs 8-bit BGR (its hue), and
    range and bearing need the size the camera model (CAM_WIDTH, CAM_HEIGHT) says: a
    grey, empty or float frame used to raise in the loop, a larger one gave wrong ranges."""
    if not isinstance(image, np.ndarray):
        return f"not an image but {type(image).__name__}"
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        return f"expected 8-bit BGR, got {image.dtype} of shape {image.shape}"
    if image.shape[:2] != (camera.height_px, camera.width_px):
        return (f"{image.shape[1]}×{image.shape[0]} px, but CAM_WIDTH × CAM_HEIGHT say "
                f"{camera.width_px}×{camera.height_px}")
    return None


class VisionPipeline:
    def __init__(self, source: FrameSource, detector: Detector, camera: CameraConfig,
                 table: ScaleTable, submit: Submit, clock: Clock,
                 snapshot_dir: Path | None = None, switch: SwitchA | None = None,
                 track_latency_s: float = 0.0,
                 verify_interval_s: float = VERIFY_INTERVAL_S,
                 targets: TargetMarkers | None = None, aimed_at: int | None = None) -> None:
        """`track_latency_s` > 0 holds each tracker report until that long after its
        frame's capture (control clock): SITL's stand-in for a slower tracker, such as the
        paper's 100 ms. The detector's latency is the worker's (`Runner.submit`); while
        tracking it runs at most every `verify_interval_s`, while detecting on every frame
        the worker takes. `targets` gives each dock partner's detector (`aim`);
        `aimed_at` is the system id `detector` looks for, when known."""
        if not (math.isfinite(track_latency_s) and track_latency_s >= 0):
            raise ValueError(f"tracker latency must be finite and >= 0, not {track_latency_s}")
        self.clock = clock
        self.track_latency_s = track_latency_s
        self._held: deque[tuple[float, TargetReport]] = deque()
        self.source = source
        self.detector = detector
        self.camera = camera
        self.table = table
        self.submit = submit
        self.snapshot_dir = snapshot_dir
        self.switch = switch or SwitchA()
        self.report = NOT_YET
        self.frame: Frame | None = None
        self.detection: tuple[Detection, float] | None = None
        """The last detection and its frame's capture time (drawn white in a snapshot)."""
        self.frames = self.detections = self.detector_runs = 0
        self._in_flight = False
        self._undetected: Frame | None = None
        self.verify_interval_s = verify_interval_s
        self._last_submit_s = -math.inf
        self._snapshot_wanted = False
        self.snapshots: list[Path] = []
        self.bad_frames = 0
        """Frames dropped as not what the camera model describes (see `frame_problem`)."""
        self._bad_said: set[str] = set()
        self.targets = targets
        """Each partner's reference (`aim`); None: `detector` is the only one."""
        self.aimed_at = aimed_at
        if targets is not None and aimed_at is not None:
            targets.add(aimed_at, detector)
        self._aim_generation = 0

    def aim(self, system_id: int) -> bool:
        """Look for boat `system_id`'s artwork from now on (a dock with it starts).

        The track and any detection in flight were of the boat looked for before, so
        both are dropped (`SwitchA` starts afresh in DETECT). False, and the detector
        unchanged, when there is no reference for it."""
        if self.targets is None:
            return False
        if system_id == self.aimed_at:
            return True
        detector = self.targets.detector(system_id)
        if detector is None:
            log.warning("no reference image of system %d: still looking for %s",
                        system_id, self.aimed_at or "the configured target")
            return False
        self.detector = detector
        self.aimed_at = system_id
        self._aim_generation += 1
        self.switch = SwitchA()
        self.report = NOT_YET
        self._held.clear()
        self.detection = None
        return True

    def step(self) -> None:
        now_s = self.clock.now_s()
        while self._held and self._held[0][0] <= now_s + 1e-9:
            self.report = self._held.popleft()[1]
        frame = self.source.read()
        problem = None if frame is None else frame_problem(frame.image_bgr, self.camera)
        if problem is not None:
            self.bad_frames += 1
            if problem not in self._bad_said:  # each kind once: a camera repeats itself
                self._bad_said.add(problem)
                log.warning("camera frame dropped: %s", problem)
            frame = None
        if frame is not None:
            self.frame = frame
            self.frames += 1
            tracked = self.switch.on_frame(frame.image_bgr)
            if tracked is not None:
                self._report_track(tracked, frame.capture_s)
            self._undetected = frame
        tracking = self.switch.state is State.TRACK
        verify_due = now_s >= self._last_submit_s + self.verify_interval_s
        if not self._in_flight and self._undetected is not None and (verify_due or not tracking):
            # the newest frame not yet detected on; a busy worker is asked again next tick
            frame = self._undetected
            search = self.switch.search(frame.image_bgr.shape)
            job = functools.partial(self.detector.detect, frame.image_bgr, search.window_px,
                                    search.target_height_px)
            done = functools.partial(self._on_detection, frame, self._aim_generation)
            if self.submit(job, frame.capture_s, done):
                self._last_submit_s = now_s
                self._in_flight = True
                self._undetected = None
                self.detector_runs += 1
        if self._snapshot_wanted and self.frame is not None:
            self._snapshot_wanted = False
            self.save_snapshot()

    def _on_detection(self, frame: Frame, generation: int, result: Stamped) -> None:
        self._in_flight = False
        if generation != self._aim_generation:
            return  # it looked for the boat aimed at before
        found: Detection | None = result.value if result.ok else None
        if found is not None:
            self.detections += 1
            self.detection = (found, frame.capture_s)
        newest = self.frame if self.frame is not None else frame
        was_tracking = self.switch.state is State.TRACK
        tracked = self.switch.on_detection(found, frame.image_bgr, newest.image_bgr)
        if tracked is not None:
            self._report_track(tracked, newest.capture_s,
                               "tracker" if was_tracking or newest is not frame else "detector")

    def _report_track(self, tracked: TrackResult, capture_s: float,
                      source: str = "tracker") -> None:
        if tracked.lost:
            report = TargetReport(False, capture_s, source=source)
        else:
            box = tracked.box_px
            u, v = tracked.centroid_px
            report = TargetReport(
                True, capture_s, (u, v), box, range_from_box(box, self.table, self.camera),
                camera_bearing_rad(u, self.camera), source, tracked.confidence)
        if self.track_latency_s > 0 and source == "tracker":
            self._held.append((capture_s + self.track_latency_s, report))
        else:
            self.report = report

    def close(self) -> None:
        """Release the camera (its capture thread stops)."""
        self.source.close()

    @property
    def snapshot_pending(self) -> bool:
        return self._snapshot_wanted

    def request_snapshot(self) -> None:
        """Write the next frame, annotated, as a JPEG in `snapshot_dir`."""
        self._snapshot_wanted = True

    def annotated(self) -> np.ndarray | None:
        """The newest frame with the detector's box (white: the artwork's outline it
        matched) and the tracker's (red: the hull's box)."""
        if self.frame is None:
            return None
        image = self.frame.image_bgr.copy()
        if self.detection is not None:
            found, _ = self.detection
            # the detector's find: the reference's outline where the homography puts it
            cv2.polylines(image, [np.round(found.quad_px).astype(np.int32).reshape(-1, 1, 2)],
                          True, WHITE, 2)
        if self.report.found and self.report.box_px is not None \
                and self.report.source == "tracker":
            x0, y0, x1, y1 = self.report.box_px
            cv2.rectangle(image, (x0, y0), (x1 - 1, y1 - 1), RED, 2)
        return image

    def save_snapshot(self) -> Path | None:
        image = self.annotated()
        if image is None or self.snapshot_dir is None or self.frame is None:
            return None
        path = self.snapshot_dir / f"vision-{round(self.frame.capture_s * 1000):09d}ms.jpg"
        try:  # a full disk or a file where the folder should be: no picture, no crash
            self.snapshot_dir.mkdir(parents=True, exist_ok=True)
            written = cv2.imwrite(str(path), image)
        except (OSError, cv2.error) as e:
            log.warning("could not write %s: %s", path, e)
            return None
        if not written:
            log.warning("could not write %s", path)
            return None
        self.snapshots.append(path)
        return path


def open_vision(camera_config: dict[str, Any], camera: CameraConfig, clock: Clock,
                submit: Submit, snapshot_dir: Path | None) -> VisionPipeline:
    """The pipeline `corral run`'s `[camera]` table describes: an OpenCV device, the
    reference photo of the target, the detector by name, and the scale table."""
    from companion.frames import CameraError, open_frame_source
    from companion.vision.detector import DETECTORS
    from companion.vision.reference import ReferenceImage
    from companion.vision.scale_table import DEFAULT_TABLE

    if "reference" not in camera_config and "references" not in camera_config:
        raise CameraError("camera: a reference image of the target is needed "
                          "(camera.reference = \"target.png\", or camera.references = "
                          "a folder of <sysid>.png)")
    name = camera_config.get("detector", "fast+sift")
    if name not in DETECTORS:
        raise CameraError(f"camera.detector = {name!r}: expected one of "
                          + ", ".join(repr(d) for d in DETECTORS))
    make = DETECTORS[name]
    targets = None
    if "references" in camera_config:  # one per partner, chosen as each dock starts
        targets = TargetMarkers.folder(Path(camera_config["references"]), make)
    if "reference" in camera_config:
        detector = make(ReferenceImage.load(Path(camera_config["reference"])))
    else:  # nothing to look for until a dock names its partner: the lowest id's artwork
        assert targets is not None
        first = min((int(p.stem) for p in Path(camera_config["references"]).glob("*.png")
                     if p.stem.isdigit()), default=None)
        found = targets.detector(first) if first is not None else None
        if found is None:
            raise CameraError(f"camera.references = {camera_config['references']!r}: "
                              "no <sysid>.png in it")
        detector = found
    table = ScaleTable.load(Path(camera_config.get("scale_table", DEFAULT_TABLE)))
    source = open_frame_source(camera_config, clock)
    return VisionPipeline(source, detector, camera, table, submit, clock, snapshot_dir,
                          targets=targets)
