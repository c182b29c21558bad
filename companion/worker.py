"""Slow work (the detector) off the control loop, each result stamped with its input's time.

The paper's two-loop controller stands on this: the tracker and the inner loop run every
tick while feature detection takes hundreds of milliseconds. A job is submitted with the
capture time of the frame it works on; its result comes back as a `Stamped` carrying that
time, so a controller can tell how old the measurement is.

Two workers behind one interface:
- `ThreadWorker` runs jobs on one background thread (a boat, on the wall clock). Jobs must
  not touch shared mutable state; they take their input and return a value.
- `LockstepWorker` runs a job at once but hands the result out only when the control clock
  has passed `stamp + latency`: the same delay a boat would see, deterministic in SITL.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Protocol

from companion.clock import Clock

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Stamped:
    """A slow job's result: `value` describes the world at `stamp_s` (control clock)."""

    value: Any
    stamp_s: float
    done_s: float
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


class Worker(Protocol):
    def submit(self, job: Callable[[], Any], stamp_s: float) -> bool:
        """Queue `job` for the input captured at `stamp_s`; False if the worker is full."""
        ...

    def results(self) -> list[Stamped]:
        """Results finished since the last call, oldest first."""
        ...

    @property
    def busy(self) -> bool: ...

    def close(self) -> None: ...


class ThreadWorker:
    """One background thread; at most `depth` jobs in flight (newer frames are refused)."""

    def __init__(self, clock: Clock, depth: int = 1) -> None:
        if depth < 1:
            raise ValueError(f"worker depth must be >= 1, not {depth}")
        self._clock = clock
        self._depth = depth
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="corral-worker")
        self._pending: deque[tuple[Future[Any], float]] = deque()

    def submit(self, job: Callable[[], Any], stamp_s: float) -> bool:
        if not math.isfinite(stamp_s):
            raise ValueError(f"stamp must be finite, not {stamp_s}")
        if len(self._pending) >= self._depth:
            return False
        self._pending.append((self._pool.submit(job), stamp_s))
        return True

    def results(self) -> list[Stamped]:
        out: list[Stamped] = []
        while self._pending and self._pending[0][0].done():
            future, stamp = self._pending.popleft()
            out.append(_finish(future, stamp, self._clock.now_s()))
        return out

    @property
    def busy(self) -> bool:
        return bool(self._pending)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class LockstepWorker:
    """Runs each job at once; releases its result `latency_s` of control time later."""

    def __init__(self, clock: Clock, latency_s: float, depth: int = 1) -> None:
        if not (math.isfinite(latency_s) and latency_s >= 0):
            raise ValueError(f"latency must be finite and >= 0, not {latency_s}")
        if depth < 1:
            raise ValueError(f"worker depth must be >= 1, not {depth}")
        self._clock = clock
        self._latency_s = latency_s
        self._depth = depth
        self._pending: deque[tuple[Future[Any], float, float]] = deque()

    def submit(self, job: Callable[[], Any], stamp_s: float) -> bool:
        if not math.isfinite(stamp_s):
            raise ValueError(f"stamp must be finite, not {stamp_s}")
        if len(self._pending) >= self._depth:
            return False
        future: Future[Any] = Future()
        try:
            future.set_result(job())
        except Exception as e:  # the job's failure is its result, never the loop's
            future.set_exception(e)
        ready_s = max(stamp_s, self._clock.now_s()) + self._latency_s
        self._pending.append((future, stamp_s, ready_s))
        return True

    def results(self) -> list[Stamped]:
        now = self._clock.now_s()
        out: list[Stamped] = []
        while self._pending and self._pending[0][2] <= now + 1e-12:
            future, stamp, ready = self._pending.popleft()
            out.append(_finish(future, stamp, ready))
        return out

    @property
    def busy(self) -> bool:
        return bool(self._pending)

    def close(self) -> None:
        self._pending.clear()


def _finish(future: Future[Any], stamp_s: float, done_s: float) -> Stamped:
    exc = future.exception()
    if exc is not None:
        log.warning("slow job for frame at %.3f s failed: %r", stamp_s, exc)
        return Stamped(None, stamp_s, done_s, error=f"{type(exc).__name__}: {exc}")
    return Stamped(future.result(), stamp_s, done_s)
