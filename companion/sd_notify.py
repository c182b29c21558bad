"""systemd's notify protocol: READY, the watchdog ping, STOPPING, one datagram each.

The service manager passes a unix datagram socket in `NOTIFY_SOCKET` (a path, or an
abstract name starting with "@") and, with `WatchdogSec=`, the period in `WATCHDOG_USEC`;
the service must say "WATCHDOG=1" more often than that or be restarted. The ping is sent
from the control loop (`Watchdog.tick`, every runner tick), so a hung loop stops pinging
while a live one, however idle its links, does not. Outside systemd all of this is a no-op.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping

from companion.clock import Clock


class Notifier:
    def __init__(self, environ: Mapping[str, str] = os.environ) -> None:
        path = environ.get("NOTIFY_SOCKET", "")
        self.address = "\0" + path[1:] if path.startswith("@") else path
        self.sent = 0
        self.errors = 0

    @property
    def enabled(self) -> bool:
        return bool(self.address)

    def notify(self, state: str) -> bool:
        """Send one state line ("READY=1", "WATCHDOG=1", "STATUS=..."); False if not sent."""
        if not self.address:
            return False
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as s:
                s.sendto(state.encode(), self.address)
        except OSError:
            self.errors += 1  # systemd gone or restarting: the boat flies on regardless
            return False
        self.sent += 1
        return True


def watchdog_period_s(environ: Mapping[str, str] = os.environ) -> float | None:
    """systemd's watchdog period, or None when there is none (or it is for another pid)."""
    usec = environ.get("WATCHDOG_USEC", "")
    pid = environ.get("WATCHDOG_PID", "")
    if not usec.isdigit() or int(usec) == 0 or (pid and pid != str(os.getpid())):
        return None
    return int(usec) / 1e6


class Watchdog:
    """Pings at half the watchdog period, as sd_watchdog_enabled(3) advises."""

    def __init__(self, notifier: Notifier, clock: Clock, period_s: float | None) -> None:
        self.notifier = notifier
        self.clock = clock
        self.interval_s = period_s / 2.0 if period_s else None
        self._next_s = clock.now_s()

    def tick(self) -> None:
        if self.interval_s is None:
            return
        now = self.clock.now_s()
        if now >= self._next_s:
            self._next_s = now + self.interval_s
            self.notifier.notify("WATCHDOG=1")
