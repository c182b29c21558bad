"""Switch A on rendered frames: the target leaves the field of view and comes back, and
another boat of the same orange crosses in front of it.

Truth is the simulator's projection of the scripted poses; the pipeline is the real one
(FAST+SIFT in a lock-step worker with the 0.3 s SITL latency, mean shift every frame).
"""

from __future__ import annotations

import math

from companion.vision.switch import State
from tests.vision.scenes import on_target, scene, still

EAST = math.pi / 2
WEST = 3 * math.pi / 2
AHEAD_M = 3.5


def sweep(t: float) -> tuple[float, float, float]:
    """Across our bow at 1 m/s to 4.5 m starboard (out of view beyond ≈ 2.8 m), and back."""
    if t < 4.5:
        return (AHEAD_M, t, EAST)
    return (AHEAD_M, max(0.0, 9.0 - t), WEST)


def test_target_leaving_the_frame_is_lost_then_found_again_on_return() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: sweep})
    s.run(11.0)
    samples = s.samples
    assert samples, "the pipeline never reported"
    # Found, on the target, within the first detection's latency and a retry or two.
    first = next(x for x in samples if x.report.found)
    assert first.time_s < 1.5
    wrong = [x for x in samples if x.report.found and not on_target(x.report, x.truths.get(1))]
    assert not wrong, f"{len(wrong)} reports off the target, first at {wrong[0].time_s:.1f} s"
    # Out of view (no pixel of it in the frame) → reported lost.
    gone = [x for x in samples if 1 not in x.now]
    assert gone, "the target never left the frame: the scene is wrong"
    assert not any(x.report.found for x in gone)
    assert s.pipeline.switch.losses >= 1
    # Back in full view (its box well inside the frame) → found again within 2 s.
    back_s = min(x.time_s for x in samples if x.time_s > 6.0 and 1 in x.truths
                 and 60 < x.truths[1].bbox_px[0] and x.truths[1].bbox_px[2] < 580)
    refound = [x for x in samples if x.time_s > back_s and x.report.found]
    assert refound and refound[0].time_s - back_s < 2.0
    assert s.pipeline.switch.state is State.TRACK
    assert s.pipeline.switch.handovers >= 2


def crossing(t: float) -> tuple[float, float, float]:
    """Port to starboard 1.8 m ahead at 0.8 m/s, passing our bow at t = 4 s."""
    return (1.8 + 0.5, -3.2 + 0.8 * t, EAST)


def test_second_boat_crossing_in_front_does_not_steal_the_track() -> None:
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(4.5, 0.3, EAST), 2: crossing})
    s.run(10.0)
    samples = s.samples
    before = [x for x in samples if 1.0 < x.time_s < 2.0]
    assert before and all(x.report.found and on_target(x.report, x.truths.get(1))
                          for x in before)
    # Whatever happens while the crosser is in front, never report it as the target for
    # more than one detector latency (3 frames at 10 Hz).
    wrong = [x for x in samples if x.report.found and not on_target(x.report, x.truths.get(1))]
    assert len({x.report.capture_s for x in wrong}) <= 3, \
        f"reported the wrong boat in {len({x.report.capture_s for x in wrong})} frames"
    # The crosser did pass in front: its true box covered the target's.
    assert any(2 in x.now and x.now[2].bbox_px[0] < x.now[1].bbox_px[0]
               and x.now[2].bbox_px[2] > x.now[1].bbox_px[2] for x in samples)
    # Once the crosser's box is clear of the target's, the target is tracked again within
    # a detection latency and a few re-detections (1.5 s), and from then on.
    clear_s = min(x.time_s for x in samples if x.time_s > 4.0 and 1 in x.now
                  and (2 not in x.now or x.now[2].bbox_px[0] > x.now[1].bbox_px[2]))
    after = [x for x in samples if x.time_s > clear_s + 1.5]
    assert after and all(x.report.found and on_target(x.report, x.truths.get(1))
                         for x in after)
