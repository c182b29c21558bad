"""The control loop's own timing: how regularly its ticks start on the wall clock.

The runner stamps each tick; this keeps the count, the achieved rate and the gaps
between ticks, so a run can say whether the loop kept its rate while slow work (the
detector) ran beside it.
"""

from __future__ import annotations

import math
from collections import deque

KEPT_GAPS = 20_000
"""The most recent gaps kept for percentiles (200 s at 100 Hz)."""


class LoopTiming:
    def __init__(self) -> None:
        self.ticks = 0
        self.first_s = math.nan
        self.last_s = math.nan
        self.max_gap_s = 0.0
        self.gaps_s: deque[float] = deque(maxlen=KEPT_GAPS)

    def tick(self, wall_s: float) -> None:
        if self.ticks:
            gap = wall_s - self.last_s
            self.gaps_s.append(gap)
            self.max_gap_s = max(self.max_gap_s, gap)
        else:
            self.first_s = wall_s
        self.last_s = wall_s
        self.ticks += 1

    @property
    def rate_hz(self) -> float:
        """Ticks per wall second since the first."""
        span = self.last_s - self.first_s
        return (self.ticks - 1) / span if self.ticks > 1 and span > 0 else math.nan

    def gap_percentile_s(self, q: float) -> float:
        if not self.gaps_s:
            return math.nan
        ordered = sorted(self.gaps_s)
        return ordered[min(len(ordered) - 1, int(q / 100.0 * len(ordered)))]
