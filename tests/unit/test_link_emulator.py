"""The link emulator: its schedule against hand calculations, and datagrams through it."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

from companion.clock import WallClock
from sim.link_emulator import (
    RADIO_57K6_BYTES_S,
    Impairment,
    ImpairmentSpec,
    LinkEmulator,
)


def binomial_band(n: int, p: float) -> tuple[float, float]:
    sigma = math.sqrt(n * p * (1 - p))
    return n * p - 4 * sigma, n * p + 4 * sigma


def test_loss_and_duplication_happen_at_the_asked_rates() -> None:
    n = 4000
    imp = Impairment(ImpairmentSpec(loss=0.25, duplicate=0.05), np.random.default_rng(7))
    copies = [len(imp.schedule(i * 0.001, 50)) for i in range(n)]
    lo, hi = binomial_band(n, 0.25)
    assert lo <= copies.count(0) <= hi and imp.stats.lost == copies.count(0)
    lo, hi = binomial_band(n - imp.stats.lost, 0.05)
    assert lo <= copies.count(2) <= hi


def test_reordered_datagrams_are_overtaken_and_the_rest_keep_their_order() -> None:
    imp = Impairment(ImpairmentSpec(reorder=0.05, delay_s=0.002, reorder_extra_s=0.02),
                     np.random.default_rng(3))
    times = [imp.schedule(i * 0.001, 50)[0] for i in range(2000)]
    late = {i for i, t in enumerate(times) if math.isclose(t - i * 0.001, 0.022)}
    assert len(late) == imp.stats.reordered and 50 < len(late) < 150
    overtaken = {i for i in range(len(times) - 1) if times[i] > times[i + 1]}
    assert overtaken <= late and overtaken
    on_time = [t for i, t in enumerate(times) if i not in late]
    assert on_time == sorted(on_time)


def test_a_57k6_radio_spaces_datagrams_by_their_air_time_and_drops_past_its_buffer() -> None:
    """100 datagrams of 90 bytes at once: each takes 90 / 7200 s = 12.5 ms of air, the
    radio holds 1 s of backlog, so the first 81 leave at 12.5 ms steps and 19 are lost."""
    spec = ImpairmentSpec(delay_s=0.0, bytes_per_s=RADIO_57K6_BYTES_S, queue_s=1.0)
    imp = Impairment(spec, np.random.default_rng(1))
    times = [imp.schedule(0.0, 90) for _ in range(100)]
    sent = [t[0] for t in times if t]
    assert len(sent) == 81 and imp.stats.overflowed == 19
    assert sent == pytest.approx([(i + 1) * 0.0125 for i in range(81)])


def test_the_same_seed_gives_the_same_schedule() -> None:
    spec = ImpairmentSpec(loss=0.1, duplicate=0.05, reorder=0.05, jitter_s=0.01)

    def run(seed: int) -> list[list[float]]:
        imp = Impairment(spec, np.random.default_rng(seed))
        return [imp.schedule(i * 0.01, 60) for i in range(500)]

    assert run(5) == run(5) and run(5) != run(6)


def test_bad_probabilities_are_refused() -> None:
    with pytest.raises(ValueError, match="loss"):
        ImpairmentSpec(loss=1.5)
    with pytest.raises(ValueError, match="bytes_per_s"):
        ImpairmentSpec(bytes_per_s=0.0)


def test_datagrams_cross_both_ways_in_order_on_a_clean_link_and_lossily_on_a_bad_one() -> None:
    for loss in (0.0, 0.5):
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(0.5)
        vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        vehicle.bind(("127.0.0.1", 0))
        vehicle.settimeout(0.5)
        spec = ImpairmentSpec(loss=loss)
        with LinkEmulator(gcs.getsockname()[1], spec, spec, seed=2, clock=WallClock()) as emu:
            got = []
            for i in range(200):
                vehicle.sendto(f"up {i}".encode(), ("127.0.0.1", emu.vehicle_port))
                if i % 20 == 19:
                    WallClock().sleep_s(0.01)  # let the proxy keep up with its buffers
            try:
                while True:
                    data, proxy = gcs.recvfrom(100)
                    got.append(data)
            except TimeoutError:
                pass
            gcs.sendto(b"down", proxy)
            replies = 0
            try:
                while vehicle.recv(100):
                    replies += 1
            except TimeoutError:
                pass
            delivered = emu.to_gcs.stats.arrived - emu.to_gcs.stats.lost
            down = emu.to_vehicle.stats.arrived - emu.to_vehicle.stats.lost
        assert len(got) == delivered and replies == down
        if loss == 0.0:
            assert got == [f"up {i}".encode() for i in range(200)] and replies == 1
        else:
            lo, hi = binomial_band(200, 0.5)
            assert lo <= len(got) <= hi
        gcs.close()
        vehicle.close()
