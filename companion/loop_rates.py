"""The vehicle's loop rates in one table, shared by real time and lock-step SITL.

Each task runs when `due` says so on the clock the runner passes in, so the same
table schedules the onboard service and the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LoopRate:
    name: str
    rate_hz: float

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


SENSOR_READ = LoopRate("sensor_read", 100.0)
INNER_LOOP = LoopRate("inner_loop", 20.0)
GUIDANCE = LoopRate("guidance", 2.0)  # the paper's GPS rate: heading updates every 0.5 s
FAILSAFE = LoopRate("failsafe", 10.0)  # a cause is acted on within 0.1 s of its timeout
VISUAL_SERVO = LoopRate("visual_servo", 20.0)  # Table 1's 50 ms base sampling (DOCK only)

# In the order they run within a tick.
LOOP_RATES = (SENSOR_READ, FAILSAFE, GUIDANCE, VISUAL_SERVO, INNER_LOOP)


class Schedule:
    """Tracks when each loop is next due; drift-free (next = previous + period)."""

    def __init__(self, rates: tuple[LoopRate, ...] = LOOP_RATES, start_s: float = 0.0) -> None:
        self._next = {r.name: start_s for r in rates}
        self._rates = {r.name: r for r in rates}

    def due(self, name: str, now_s: float) -> bool:
        if now_s + 1e-9 < self._next[name]:
            return False
        period = self._rates[name].period_s
        self._next[name] += period
        if self._next[name] < now_s:  # fell behind: skip, do not burst
            self._next[name] = now_s + period
        return True
