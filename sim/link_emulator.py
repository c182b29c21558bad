"""A bad radio between a vehicle and a ground station: a UDP proxy on 127.0.0.1.

Each direction drops, duplicates, reorders and delays datagrams, and may be held to a
bandwidth like a 57.6 kbit/s telemetry radio (a datagram occupies the air for its size
over the rate; a backlog beyond `queue_s` is dropped, as a radio's buffer overflows).
Every random draw comes from one seeded `np.random.Generator` per direction, in the
order the datagrams arrive, so a run is repeatable given the same traffic.

Topology: the vehicle sends to `vehicle_port` (its `udpout:127.0.0.1:PORT`); the proxy
forwards to the ground station listening on `gcs_port`, and the ground station's replies
go back to wherever the vehicle sent from. The scheduling (`Impairment`) is pure; the
sockets and the thread live in `LinkEmulator`.
"""

from __future__ import annotations

import heapq
import itertools
import selectors
import socket
import threading
from dataclasses import dataclass

import numpy as np

from companion.clock import Clock

UDP_MAX = 65535
RADIO_57K6_BYTES_S = 57_600 / 8


@dataclass(frozen=True)
class ImpairmentSpec:
    """One direction of the link. Probabilities per datagram; times in seconds."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.002
    jitter_s: float = 0.0
    reorder_extra_s: float = 0.02  # a reordered datagram is held this much longer
    bytes_per_s: float | None = None  # None: no bandwidth cap
    queue_s: float = 1.0  # backlog a capped link holds before it drops

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name}={p}: a probability is in 0..1")
        if self.delay_s < 0 or self.jitter_s < 0 or self.reorder_extra_s < 0:
            raise ValueError("delays cannot be negative")
        if self.bytes_per_s is not None and not self.bytes_per_s > 0:
            raise ValueError(f"bytes_per_s={self.bytes_per_s}: must be > 0")


@dataclass
class ImpairmentStats:
    arrived: int = 0
    lost: int = 0
    overflowed: int = 0
    duplicated: int = 0
    reordered: int = 0


class Impairment:
    """When (if ever) each copy of a datagram leaves: the pure core of one direction."""

    def __init__(self, spec: ImpairmentSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.stats = ImpairmentStats()
        self._air_free_s = 0.0  # when the radio finishes sending what it already holds

    def schedule(self, now_s: float, n_bytes: int) -> list[float]:
        """Release times of the copies of one datagram that arrives at `now_s` (maybe none)."""
        s = self.spec
        self.stats.arrived += 1
        # Draw every number for every datagram, whatever happens to it, so one decision
        # never shifts the random stream of the next.
        lost, dup, reorder, jitter, dup_jitter = self.rng.random(5)
        if lost < s.loss:
            self.stats.lost += 1
            return []
        copies = 2 if dup < s.duplicate else 1
        self.stats.duplicated += copies - 1
        times = []
        for i in range(copies):
            start_s = now_s
            if s.bytes_per_s is not None:
                start_s = max(now_s, self._air_free_s)
                if start_s - now_s > s.queue_s:
                    self.stats.overflowed += 1
                    continue
                self._air_free_s = start_s + n_bytes / s.bytes_per_s
                start_s = self._air_free_s
            delay = s.delay_s + s.jitter_s * (jitter if i == 0 else dup_jitter)
            if i == 0 and reorder < s.reorder:
                self.stats.reordered += 1
                delay += s.reorder_extra_s
            times.append(start_s + delay)
        return times


class LinkEmulator:
    """The proxy: `start()` runs it in a thread, `stop()` ends it. Use as a context manager."""

    def __init__(self, gcs_port: int, to_gcs: ImpairmentSpec, to_vehicle: ImpairmentSpec,
                 seed: int, clock: Clock) -> None:
        """`to_gcs` impairs the vehicle's datagrams, `to_vehicle` the ground station's."""
        rng_up, rng_down = np.random.default_rng(seed).spawn(2)
        self.to_gcs = Impairment(to_gcs, rng_up)
        self.to_vehicle = Impairment(to_vehicle, rng_down)
        self.clock = clock
        self.gcs_addr = ("127.0.0.1", gcs_port)
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_side.bind(("127.0.0.1", 0))
        self.gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs_side.bind(("127.0.0.1", 0))
        for s in (self.vehicle_side, self.gcs_side):
            s.setblocking(False)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.vehicle_port = self.vehicle_side.getsockname()[1]
        self.vehicle_addr: tuple[str, int] | None = None
        self._queue: list[tuple[float, int, socket.socket, bytes, tuple[str, int] | None]] = []
        self._order = itertools.count()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="link-emulator", daemon=True)

    def start(self) -> LinkEmulator:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.vehicle_side.close()
        self.gcs_side.close()

    def __enter__(self) -> LinkEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self.vehicle_side, selectors.EVENT_READ)
        sel.register(self.gcs_side, selectors.EVENT_READ)
        try:
            while not self._stop.is_set():
                now = self.clock.now_s()
                wait = 0.05 if not self._queue else min(0.05, max(0.0, self._queue[0][0] - now))
                for key, _ in sel.select(wait):
                    self._receive(key.fileobj)  # type: ignore[arg-type]
                self._release(self.clock.now_s())
        finally:
            sel.close()

    def _receive(self, sock: socket.socket) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # the other side is not up yet
                continue
            now = self.clock.now_s()
            if sock is self.vehicle_side:
                self.vehicle_addr = addr
                times = self.to_gcs.schedule(now, len(data))
                out, dest = self.gcs_side, self.gcs_addr
            else:
                times = self.to_vehicle.schedule(now, len(data))
                out, dest = self.vehicle_side, None  # to the vehicle's latest address
            for t in times:
                heapq.heappush(self._queue, (t, next(self._order), out, data, dest))

    def _release(self, now_s: float) -> None:
        while self._queue and self._queue[0][0] <= now_s:
            _, _, sock, data, dest = heapq.heappop(self._queue)
            dest = dest or self.vehicle_addr
            if dest is None:
                continue
            try:
                sock.sendto(data, dest)
            except (BlockingIOError, ConnectionRefusedError):
                pass  # a full or absent receiver loses it, as over the air
