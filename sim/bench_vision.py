"""`corral bench --vision`: the vision rows. Figures only; nothing here passes or fails.

- Per-frame CPU time on one core at 640×480 of each detector, beside the paper's 1000 ms
  (Core 2 Duo): OpenCV's SIFT on the whole frame and a plain FAST + SIFT pass over it
  (no budget, no window: the baselines),
  our detector with no prior (hull-coloured proposals, then the frame), and re-detection
  in a window around the predicted position (Switch A's case while tracking).
- Per-frame time of the mean-shift tracker, beside the paper's 100 ms.
- The control loop's own rate in real-time SITL with 4 boats, cameras and the detector
  running on a worker thread (real latency), against the 100 Hz tick.
- With `--vision-table`, the accuracy table by range (`sim.vision_accuracy`).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable

import cv2

from companion.clock import thread_cpu_s
from companion.vision.detector import DETECTORS, FAST_THRESHOLD, SIFT_SIZE_PX
from companion.vision.hull import grow
from companion.vision.reference import ReferenceImage
from companion.vision.tracker import HueTracker
from sim.camera import CameraFrame, marker_image
from sim.vision_cli import staged_frame

BENCH_RANGES_M = (1.5, 3.0, 5.0, 8.0)
PAPER_DETECT_MS, PAPER_TRACK_MS = 1000.0, 100.0


def bench_frames() -> list[CameraFrame]:
    """The target at several ranges and angles, calm water (8 frames)."""
    frames = []
    for i, r in enumerate(BENCH_RANGES_M):
        for approach in (math.pi / 2, math.pi / 5):
            frames.append(staged_frame(r, math.radians(-15 + 10 * i), approach, "calm",
                                       seed=i).frame)
    return frames


def _median_ms(fn: Callable[[], object], reps: int) -> float:
    """Median CPU time of `fn` on this thread (ms), with OpenCV held to this one thread:
    the cost on one core, not the wall time a loaded machine stretches."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        times = []
        for _ in range(reps):
            t0 = thread_cpu_s()
            fn()
            times.append((thread_cpu_s() - t0) * 1000.0)
    finally:
        cv2.setNumThreads(threads)
    return statistics.median(times)


def plain_fast_sift_ms(frames: list[CameraFrame], reps: int) -> float:
    """Every FAST corner of the whole frame described by SIFT: no window, no budget."""
    fast = cv2.FastFeatureDetector_create(FAST_THRESHOLD)
    sift = cv2.SIFT_create()
    grays = [cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY) for f in frames]

    def run() -> None:
        for g in grays:
            kps = [cv2.KeyPoint(k.pt[0], k.pt[1], SIFT_SIZE_PX, 0.0) for k in fast.detect(g)]
            sift.compute(g, kps)
    return _median_ms(run, reps) / len(frames)


def plain_sift_ms(frames: list[CameraFrame], reps: int) -> float:
    """OpenCV's own SIFT, detector and descriptor, on the whole frame (the usual baseline)."""
    sift = cv2.SIFT_create()
    grays = [cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY) for f in frames]

    def run() -> None:
        for g in grays:
            sift.detectAndCompute(g, None)
    return _median_ms(run, reps) / len(frames)


def detector_ms(name: str, frames: list[CameraFrame], reps: int,
                windowed: bool) -> tuple[float, int]:
    """Median ms a frame, and how many of the frames it found the target in."""
    detector = DETECTORS[name](ReferenceImage.from_array(marker_image(1), "boat 1"))
    boxes = [next(t for t in f.targets if t.boat_index == 1).bbox_px for f in frames]
    searches = [(grow(b, 1.0, 640, 480), float(b[3] - b[1])) if windowed else (None, None)
                for b in boxes]
    found = sum(detector.detect(f.image, *s) is not None for f, s in zip(frames, searches,
                                                                           strict=True))

    def run() -> None:
        for f, s in zip(frames, searches, strict=True):
            detector.detect(f.image, *s)
    return _median_ms(run, reps) / len(frames), found


def tracker_ms(frames: list[CameraFrame], reps: int) -> float:
    trackers = []
    for f in frames:
        t = HueTracker()
        t.start(f.image, next(t for t in f.targets if t.boat_index == 1).bbox_px)
        trackers.append((t, t.box))

    def run() -> None:
        for (t, box), f in zip(trackers, frames, strict=True):
            t.box = box  # the same step each time: from the start box on its frame
            t.update(f.image)
    return _median_ms(run, reps * 10) / len(frames)


def column(sitl: object, spacing_m: float = 3.0) -> None:
    """Line the boats up astern of one another, heading north, each a little to the side:
    every boat but the last sees the boat it looks for (the next) ahead."""
    for i, boat in enumerate(sitl.world.boats):  # type: ignore[attr-defined]
        body = boat.hull.body
        body.position = (0.4 * (i % 2), spacing_m * i)
        body.angle = math.pi / 2
        body.velocity = (0.0, 0.0)
        boat.hull.after_step = (0.0, 0.0, body.angle)


def realtime_loop(boats: int = 4, seconds: float = 10.0,
                  vision: bool = True) -> dict[str, float]:
    """Real-time SITL (speedup 1), the detector on a worker thread (its real latency);
    `vision` False: the same with the cameras only, the loop's baseline."""
    from autopilot_bridge.link import free_loopback_port, open_link
    from sim.scenarios import SCENARIOS
    from sim.sitl import Sitl

    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    sitl = Sitl(boats, [link], seed=1, speedup=1.0, cameras=True, vision=vision,
                detector_latency_s=None, scenario=SCENARIOS["calm"])
    column(sitl)
    try:
        sitl.run(seconds)
        t = sitl.runner.timing
        pipes = [b.autopilot.vision for b in sitl.boats if b.autopilot.vision is not None]
        return {"rate_hz": t.rate_hz, "p50_ms": 1000 * t.gap_percentile_s(50),
                "p99_ms": 1000 * t.gap_percentile_s(99), "max_ms": 1000 * t.max_gap_s,
                "detector_runs_s": sum(p.detector_runs for p in pipes) / seconds,
                "found_boats": sum(p.report.found for p in pipes),
                "tick_faults": sitl.runner.tick_faults}
    finally:
        sitl.close()


def run(reps: int = 5, table: bool = False, views_per_bin: int = 8,
        loop_seconds: float = 10.0) -> None:
    frames = bench_frames()
    plain = plain_fast_sift_ms(frames, reps)
    sift_ms = plain_sift_ms(frames, max(1, reps // 2))
    print("| row | Corral (CPU ms a frame, one core) | paper (Core 2 Duo) | frames found |")
    print("|---|---|---|---|")
    print(f"| OpenCV SIFT (its own detector and descriptors), whole 640×480 frame | "
          f"{sift_ms:.1f} | {PAPER_DETECT_MS:.0f} | — |")
    print(f"| plain FAST+SIFT, whole 640×480 frame, no budget | {plain:.1f} | "
          f"{PAPER_DETECT_MS:.0f} | — |")
    for name in DETECTORS:
        for windowed in (False, True):
            ms, found = detector_ms(name, frames, reps, windowed)
            where = "window around predicted position" if windowed else "no prior (whole frame)"
            print(f"| detector {name}, {where} | {ms:.1f} ({1000 / ms:.0f} Hz) | "
                  f"{PAPER_DETECT_MS:.0f} | {found}/{len(frames)} |")
    tr = tracker_ms(frames, reps)
    print(f"| tracker mean-shift | {tr:.3f} ({1000 / tr:.0f} Hz) | {PAPER_TRACK_MS:.0f} | — |")
    print(f"\nreal-time SITL, 4 boats, cameras 10 Hz, {loop_seconds:g} s, the loop's own timing:")
    print("| run | loop rate (of 100 Hz) | tick gap median | p99 | max | detections/s | "
          "boats tracking at the end |")
    print("|---|---|---|---|---|---|---|")
    for vision in (False, True):
        loop = realtime_loop(seconds=loop_seconds, vision=vision)
        label = "cameras + FAST+SIFT on a worker thread" if vision else "cameras only"
        print(f"| {label} | {loop['rate_hz']:.1f} Hz | {loop['p50_ms']:.1f} ms | "
              f"{loop['p99_ms']:.1f} ms | {loop['max_ms']:.1f} ms | "
              f"{loop['detector_runs_s']:.1f} | {loop['found_boats']:.0f} of 3 |")
    if table:
        from companion.vision.scale_table import DEFAULT_TABLE, ScaleTable
        from sim.vision_accuracy import evaluate, format_table

        scale = ScaleTable.load(DEFAULT_TABLE)
        ref = ReferenceImage.from_array(marker_image(1), "boat 1")
        decoy = ReferenceImage.from_array(marker_image(2), "boat 2")
        for name, cls in DETECTORS.items():
            scores = evaluate(cls(ref), scale, views_per_bin, decoy=cls(decoy))
            print()
            print(format_table(f"{name}, calm + river + choppy, {views_per_bin} views per "
                               "bin per sea state", scores))
