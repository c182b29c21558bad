"""Who may command the fleet from the page: a token, a rate limit, and a log of every command.

Decisions (the issue asks for a token "when bound to another interface"):
- The server always has a token. On loopback it may be made up at start and printed with
  the page's address; on any other interface the operator must give one (a file or the
  environment), so a tablet's user can be told it and nobody reads it off a console.
- Reading the fleet's picture needs the token too, except on loopback.
- Commands always need it: a page that has not sent the token is refused, whatever the
  interface. A WebSocket whose `Origin` is not the server's own is refused outright, so
  another web site open in the operator's browser cannot drive the boats.
- Commands are rate-limited per client by a token bucket (`RATE_BURST` at once,
  `RATE_PER_S` sustained); a refused command is logged too.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import secrets
import threading
from dataclasses import dataclass, field

from companion.clock import WallClock

RATE_BURST = 5
"""Commands a client may send at once (a plan, an upload, an arm and a start in a row)."""
RATE_PER_S = 1.0
"""Commands per second a client may send for long."""
LOG_KEPT = 500

log = logging.getLogger("corral.station.web")


def is_loopback(host: str) -> bool:
    if host in ("localhost", ""):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    return secrets.token_urlsafe(18)


class AccessError(ValueError):
    """The server cannot start with this access configuration."""


@dataclass
class Access:
    """The server's access rules: its token and whether reading is open (loopback)."""

    token: str
    read_open: bool

    @classmethod
    def for_host(cls, host: str, token: str | None) -> Access:
        loop = is_loopback(host)
        if token is not None and len(token) < 8:
            raise AccessError("the token must have at least 8 characters")
        if token is None:
            if not loop:
                raise AccessError(f"bound to {host}: give a token (--token-file FILE or "
                                  "CORRAL_STATION_TOKEN); only 127.0.0.1 may run without one")
            token = new_token()
        return cls(token, read_open=loop)

    def check(self, offered: str | None) -> bool:
        return offered is not None and hmac.compare_digest(offered.encode(), self.token.encode())


@dataclass
class RateLimiter:
    """A token bucket per client: `burst` commands at once, refilled at `per_s`."""

    clock: WallClock = field(default_factory=WallClock)
    burst: float = RATE_BURST
    per_s: float = RATE_PER_S
    _buckets: dict[str, tuple[float, float]] = field(default_factory=dict)

    def allow(self, client: str) -> bool:
        now = self.clock.now_s()
        level, t = self._buckets.get(client, (self.burst, now))
        level = min(self.burst, level + (now - t) * self.per_s)
        if level < 1.0:
            self._buckets[client] = (level, now)
            return False
        self._buckets[client] = (level - 1.0, now)
        return True


@dataclass(frozen=True)
class CommandRecord:
    t_s: float
    who: str
    command: str
    args: dict
    outcome: str  # accepted, or why it was refused

    def to_dict(self) -> dict:
        return {"t_s": round(self.t_s, 3), "who": self.who, "command": self.command,
                "args": self.args, "outcome": self.outcome}


@dataclass
class CommandLog:
    """Every command the page sent, with who sent it and what became of it."""

    clock: WallClock = field(default_factory=WallClock)
    records: list[CommandRecord] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, who: str, command: str, args: dict, outcome: str) -> CommandRecord:
        """From the server's loop (a command sent) and the station's thread (its outcome)."""
        rec = CommandRecord(self.clock.now_s(), who, command, _loggable(args), outcome)
        with self._lock:
            self.records.append(rec)
            del self.records[:-LOG_KEPT]
        log.info("command %s from %s: %s (%s)", command, who, outcome, rec.args)
        return rec


def _loggable(args: dict) -> dict:
    """The arguments as logged: a GeoJSON document is named, not copied."""
    out = {}
    for k, v in args.items():
        if isinstance(v, dict | list) and len(repr(v)) > 200:
            out[k] = f"<{type(v).__name__} of {len(repr(v))} chars>"
        else:
            out[k] = v
    return out
