"""The loop's own timing, against tick times worked by hand."""

from __future__ import annotations

import math

import pytest

from companion.loop_timing import LoopTiming


def test_rate_and_gaps_of_a_loop_with_one_late_tick() -> None:
    timing = LoopTiming()
    # 100 Hz, except that the tick due at 0.50 s starts at 0.58 s, and the rest follow it
    times = [k * 0.01 for k in range(50)] + [0.58 + k * 0.01 for k in range(51)]
    for t in times:
        timing.tick(t)
    assert timing.ticks == 101
    assert timing.rate_hz == pytest.approx(100 / 1.08)  # 100 gaps over 1.08 s
    assert timing.max_gap_s == pytest.approx(0.09)
    assert timing.gap_percentile_s(50) == pytest.approx(0.01)
    assert timing.gap_percentile_s(100) == pytest.approx(0.09)


def test_no_rate_before_two_ticks() -> None:
    timing = LoopTiming()
    assert math.isnan(timing.rate_hz) and math.isnan(timing.gap_percentile_s(99))
    timing.tick(3.0)
    assert math.isnan(timing.rate_hz)
