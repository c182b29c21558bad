"""systemd's notify protocol: datagrams on the socket it names, the watchdog at half its
period on the loop's clock, and nothing at all outside systemd."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from companion.clock import SimClock
from companion.sd_notify import Notifier, Watchdog, watchdog_period_s


def test_pings_at_half_the_watchdog_period_on_the_loop_clock(tmp_path: Path) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(tmp_path / "notify"))
    sock.settimeout(0.5)
    clock = SimClock()
    notifier = Notifier({"NOTIFY_SOCKET": str(tmp_path / "notify")})
    watchdog = Watchdog(notifier, clock, watchdog_period_s({"WATCHDOG_USEC": "2000000"}))
    for _ in range(300):  # 3 s of 10 ms ticks
        watchdog.tick()
        clock.advance(0.01)
    assert notifier.sent == 3  # at 0, 1 and 2 s
    assert [sock.recv(64) for _ in range(3)] == [b"WATCHDOG=1"] * 3
    sock.close()


def test_an_abstract_socket_name_is_reached(tmp_path: Path) -> None:
    name = f"corral-test-{tmp_path.name}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + name)
    sock.settimeout(0.5)
    assert Notifier({"NOTIFY_SOCKET": "@" + name}).notify("READY=1")
    assert sock.recv(64) == b"READY=1"
    sock.close()


@pytest.mark.parametrize("environ", [{}, {"WATCHDOG_USEC": "0"}, {"WATCHDOG_USEC": "x"},
                                     {"WATCHDOG_USEC": "5000000", "WATCHDOG_PID": "1"}])
def test_no_watchdog_outside_systemd_or_for_another_process(environ: dict[str, str]) -> None:
    assert watchdog_period_s(environ) is None
    notifier = Notifier({})
    Watchdog(notifier, SimClock(), None).tick()
    assert not notifier.enabled and not notifier.notify("READY=1") and notifier.sent == 0


def test_systemd_gone_is_counted_not_raised(tmp_path: Path) -> None:
    notifier = Notifier({"NOTIFY_SOCKET": str(tmp_path / "nobody-listens")})
    assert not notifier.notify("WATCHDOG=1")
    assert notifier.errors == 1
