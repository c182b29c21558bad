"""The only module that reads the operating system's clock.

Everything that waits or stamps takes a `Clock`: the SITL runner hands out a
`SimClock` it advances in lock-step; the onboard service uses `WallClock`.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float:
        """Seconds on a monotonic time-line that starts near zero at boot."""
        ...


class WallClock:
    """Monotonic wall time, counted from construction (the vehicle's boot)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self._t0

    def sleep_s(self, dt_s: float) -> None:
        if dt_s > 0:
            time.sleep(dt_s)


class SimClock:
    """Simulated time: advances only when the runner says so."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t_s = start_s

    def now_s(self) -> float:
        return self._t_s

    def advance(self, dt_s: float) -> None:
        if dt_s < 0:
            raise ValueError(f"time cannot go back ({dt_s} s)")
        self._t_s += dt_s


def unix_time_us() -> int:
    """UTC wall time in microseconds, for SYSTEM_TIME and the tlog stamps."""
    return time.time_ns() // 1000


def perf_s() -> float:
    """A high-resolution timer for benchmarks only."""
    return time.perf_counter()


def process_cpu_s() -> float:
    """CPU time this process has used, every thread together: for tests that check a loop
    does not spin while it waits."""
    return time.process_time()


def thread_cpu_s() -> float:
    """CPU time of the calling thread (s): a benchmark's cost on one core, whatever else
    the machine runs."""
    return time.thread_time()
