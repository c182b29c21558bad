"""MAVLink 2 message signing: who may command the boat, and proof that a frame is fresh.

The rules, from the MAVLink signing guide and what ArduPilot does, and where we chose:

* **Key.** 32 bytes. A key file holds either 64 hex digits (the key itself) or a line
  `passphrase: TEXT`, whose SHA-256 is the key (MAVProxy's `signing setup` and QGC derive
  the key the same way, so the three agree on one passphrase). An all-zero key means
  "no signing", as SETUP_SIGNING defines it.
* **Where the key lives.** Either a file the operator names (`[links] signing_key` in the
  `corral run` config): fixed, SETUP_SIGNING cannot change it; or the boat's store,
  `signing.key` in its state directory, which SETUP_SIGNING writes.
* **SETUP_SIGNING** (addressed to this system) is obeyed when it is signed with the
  current key, on any link; or, while the boat has no key yet, when it comes over a
  trusted link: a serial cable, or a socket on the loopback address (a GCS on the same
  computer). That is the first setup; after it, only a key holder may change or clear the
  key. A boat that lost its key is reset by deleting `signing.key` on board. (ArduPilot
  instead accepts anything unsigned on its USB channel 0; we do not exempt a link.)
* **Timestamps** count 10 µs since 2015-01-01 00:00 UTC, rise by at least one per frame
  sent, follow the boat's clock between frames, and jump to the newest timestamp heard
  in a good signed frame. The timestamp is saved whenever it has moved on 30 s since the
  last save; at start the boat uses the larger of the computer's UTC time and the saved
  value plus two minutes, so no frame it heard before a restart can be replayed after
  it, even one heard just before the last save was due (30 s) and within the one-minute
  window a new stream gets.
* **Streams.** Each (link id, system, component) is a stream whose timestamps must rise;
  a stream first seen is accepted when its timestamp is at most one minute behind ours.
  Unlike pymavlink's parser we record a stream only after its signature checks out, so a
  forged frame with a huge timestamp cannot lock the real GCS out. A stream whose last
  timestamp is more than the one-minute window behind ours is forgotten: any frame of it
  would now fail the new-stream rule anyway, so forgetting opens no replay, and a GCS
  that reconnects with a new link id (pymavlink counts them up) does not fill the table.
  The table is bounded (`MAX_STREAMS`): when full of live streams, new ones are refused
  (only key holders can create streams).
* **Link ids**: the index of the link in the router, as the C library uses the channel.
* **Outgoing**: with a key loaded every frame is signed, on every link, each link with its
  own sequence numbers and link id. MAVLink 2 receivers without a key read signed frames
  (pymavlink, MAVSDK and QGC skip the check), so unsigned listeners still see telemetry.
* **Incoming**, with `SIGN_REQUIRE` = 1: only good signed frames are obeyed, except
  HEARTBEAT, RADIO_STATUS and RADIO (a telemetry radio injects those unsigned, as
  ArduPilot accepts them) and, while `SIGN_UNSIGNED_RO` = 1, the read-only requests an
  unsigned listener needs to watch (parameter reads, mission download, TIMESYNC, PING).
  Everything else unsigned (commands, PARAM_SET, mission writes, SET_MODE,
  MANUAL_CONTROL, SETUP_SIGNING, stream-rate requests...) is ignored and counted. A frame
  that carries a signature that does not verify, or a replayed one, is never obeyed,
  required or not. A message accepted with a good signature has pymavlink's `_signed`
  set, so other services (the GCS-lost failsafe) can tell a signed heartbeat.
* With `SIGN_REQUIRE` = 1 and no key at all the boat fails closed: nothing but the
  exempt messages and a first SETUP_SIGNING over a trusted link is obeyed.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from autopilot_bridge.dialect import mavlink
from autopilot_bridge.link import LinkSpec
from companion.clock import Clock, unix_time_us
from params import ParamDef, ParamStore, ParamType
from params.atomic import StateWriteError, write_state

M = mavlink
log = logging.getLogger(__name__)

EPOCH_2015_UNIX_S = 1_420_070_400
TICKS_PER_S = 100_000  # the signing timestamp counts 10 µs
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S
SAVE_ADVANCE_TICKS = 30 * TICKS_PER_S
RESTART_MARGIN_TICKS = 120 * TICKS_PER_S
MAX_STREAMS = 64
NOTICE_EVERY_S = 10.0  # at most one "ignored N unsigned" STATUSTEXT this often
PRUNE_EVERY_S = 10.0  # how often streams out of the window are forgotten
KEY_BYTES = 32
SIGNATURE_BLOCK_BYTES = 13  # link id (1), timestamp (6), signature (6)
TIMESTAMP_MAX = (1 << 48) - 1
"""The signature block carries 6 bytes of timestamp: a larger one cannot be sent."""
PASSPHRASE_PREFIX = "passphrase:"
KEY_FILE = "signing.key"
TIMESTAMP_FILE = "signing.timestamp"

ALWAYS_UNSIGNED = frozenset({"HEARTBEAT", "RADIO_STATUS", "RADIO"})
READ_ONLY = frozenset({"TIMESYNC", "PING", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST",
                       "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST"})

PARAMS = (
    ParamDef("SIGN_REQUIRE", ParamType.INT32, 0, 0, 1, "",
             "MAVLink 2 signing required: only messages signed with the boat's key are "
             "obeyed; unsigned or wrongly signed commands, parameter and mission writes, mode "
             "changes and manual control are ignored and counted. HEARTBEAT and RADIO_STATUS "
             "are accepted unsigned. Without a key nothing is obeyed (fail closed).",
             values=((0, "Off"), (1, "Required"))),
    ParamDef("SIGN_UNSIGNED_RO", ParamType.INT32, 1, 0, 1, "",
             "With SIGN_REQUIRE: an unsigned listener may still read (parameter reads, "
             "mission download, TIMESYNC, PING). Telemetry streams reach every listener "
             "either way.", values=((0, "Refused"), (1, "Answered"))),
)


class SigningKeyError(ValueError):
    """A key file that cannot be used, with the reason."""


def parse_key(text: str, where: str) -> bytes:
    """The 32-byte key a key file's text gives: 64 hex digits, or `passphrase: TEXT`."""
    s = text.strip()
    if s.lower().startswith(PASSPHRASE_PREFIX):
        phrase = s[len(PASSPHRASE_PREFIX):].strip()
        if not phrase:
            raise SigningKeyError(f"{where}: empty passphrase")
        return hashlib.sha256(phrase.encode("utf-8")).digest()
    try:
        key = bytes.fromhex(s)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"{where}: expected {2 * KEY_BYTES} hex digits (a 32-byte key) "
                              f"or '{PASSPHRASE_PREFIX} TEXT'")
    return key


def ticks_from_unix_us(unix_us: int) -> int:
    """A signing timestamp (10 µs since 2015-01-01 UTC) from UTC microseconds."""
    return max(0, unix_us - EPOCH_2015_UNIX_S * 1_000_000) // 10


def is_trusted(spec: LinkSpec) -> bool:
    """A link an attacker cannot reach without the boat or its computer: a cable, loopback."""
    if spec.kind == "serial":
        return True
    try:
        return ipaddress.ip_address(spec.host).is_loopback
    except ValueError:
        return spec.host == "localhost"


@dataclass(frozen=True)
class SigningConfig:
    """Where a boat's key and timestamp live; `unix_us` is the UTC seam (tests fix it)."""

    key_path: Path | None = None
    key_writable: bool = True
    """False for a key file the operator named: SETUP_SIGNING cannot change it."""
    timestamp_path: Path | None = None
    unix_us: Callable[[], int] = unix_time_us

    @classmethod
    def for_state_dir(cls, state_dir: Path | None, key_file: Path | None = None,
                      unix_us: Callable[[], int] = unix_time_us) -> SigningConfig:
        if state_dir is None:
            return cls(key_file, key_file is None, None, unix_us)
        return cls(key_file or state_dir / KEY_FILE, key_file is None,
                   state_dir / TIMESTAMP_FILE, unix_us)


@dataclass
class SigningStats:
    """What the signing gate let through and what it refused, by reason and by message."""

    signed: int = 0
    unsigned: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    """Reason -> count: unsigned, bad_signature, replayed, old_stream, streams_full, no_key
    (signed, but required with no key to check it), setup (a SETUP_SIGNING refused)."""
    rejected_types: Counter[str] = field(default_factory=Counter)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


class Signing:
    """One boat's signing state: its key, its timestamp, the streams it has heard."""

    def __init__(self, params: ParamStore, system_id: int, component_id: int, clock: Clock,
                 links: list[LinkSpec], config: SigningConfig,
                 statustext: Callable[[int, str], None]) -> None:
        self.params = params
        self.system_id = system_id
        self.component_id = component_id
        self.clock = clock
        self.trusted = [is_trusted(spec) for spec in links]
        self.config = config
        self._statustext = statustext
        self.stats = SigningStats()
        self.streams: dict[tuple[int, int, int], int] = {}
        self.key = self._load_key()
        saved = self._load_timestamp()
        start = ticks_from_unix_us(config.unix_us())
        if start > TIMESTAMP_MAX - RESTART_MARGIN_TICKS:
            # a clock past 2104 (a flat RTC reads garbage): no 6-byte timestamp counts that
            # far, so it says nothing; the saved value, or the first signed frame, sets it
            log.warning("UTC clock beyond the signing timestamp's range, ignored")
            start = 0
        if saved is not None:
            start = max(start, saved + RESTART_MARGIN_TICKS)
        self._base_ticks = start
        self._base_s = clock.now_s()
        self.timestamp = start
        self._saved_ticks = saved if saved is not None else -SAVE_ADVANCE_TICKS
        self._encoders = [self._encoder(i) for i in range(len(links))]
        self._reported_total = 0
        self._next_notice_s = 0.0
        self._next_prune_s = 0.0

    # ------------------------------------------------------------- state
    @property
    def active(self) -> bool:
        """A key is loaded: outgoing frames are signed, signatures are checked."""
        return self.key is not None

    @property
    def required(self) -> bool:
        return int(self.params.get("SIGN_REQUIRE")) == 1

    def _load_key(self) -> bytes | None:
        path = self.config.key_path
        if path is not None and not path.exists() and not self.config.key_writable:
            raise SigningKeyError(f"{path}: no such signing key file")
        if path is None or not path.exists():
            return None
        try:
            key = parse_key(path.read_text(encoding="utf-8"), str(path))
        except (OSError, UnicodeDecodeError) as e:
            raise SigningKeyError(f"{path}: {e}") from None
        return None if key == bytes(KEY_BYTES) else key

    def _load_timestamp(self) -> int | None:
        path = self.config.timestamp_path
        if path is None or not path.exists():
            return None
        try:
            saved = int(path.read_text(encoding="ascii").strip())
            if not 0 <= saved <= TIMESTAMP_MAX - RESTART_MARGIN_TICKS:
                raise ValueError(saved)  # no 6-byte timestamp: a corrupt file
            return saved
        except (OSError, ValueError, UnicodeDecodeError):
            # Unreadable: the UTC clock alone sets the start, and the log says so.
            log.warning("%s: unreadable signing timestamp, starting from UTC", path)
            return None

    def _encoder(self, link: int) -> mavlink.MAVLink:
        enc = M.MAVLink(None, srcSystem=self.system_id, srcComponent=self.component_id)
        enc.signing.link_id = link
        enc.signing.secret_key = self.key
        enc.signing.sign_outgoing = self.key is not None
        return enc

    def _set_key(self, key: bytes | None, initial_ticks: int) -> None:
        self.key = key
        self.streams.clear()  # a new key starts every stream afresh
        self.timestamp = max(self.timestamp, initial_ticks)
        for enc in self._encoders:
            enc.signing.secret_key = key
            enc.signing.sign_outgoing = key is not None

    # ----------------------------------------------------------- outgoing
    def now_ticks(self) -> int:
        """The boat's clock in signing units (UTC at start, then the monotonic clock)."""
        return self._base_ticks + int((self.clock.now_s() - self._base_s) * TICKS_PER_S)

    def next_timestamp(self) -> int:
        self.timestamp = max(self.timestamp + 1, self.now_ticks())
        return self.timestamp

    def pack(self, msg: object, link: int) -> bytes:
        """`msg` framed and signed for `link` (its own sequence numbers and link id)."""
        enc = self._encoders[link]
        enc.signing.timestamp = self.next_timestamp()
        return msg.pack(enc)  # type: ignore[attr-defined, no-any-return]

    # ----------------------------------------------------------- incoming
    def accept(self, msg: object, link: int) -> bool:
        """Whether the vehicle may act on `msg` heard on `link`; refusals are counted."""
        buf = bytes(msg.get_msgbuf())  # type: ignore[attr-defined]
        kind = msg.get_type()  # type: ignore[attr-defined]
        signed = buf[:1] == b"\xfd" and bool(buf[2] & M.MAVLINK_IFLAG_SIGNED)
        if signed:
            reason = self._verify(buf, msg, link)
            if reason is None:
                msg._signed = True  # type: ignore[attr-defined]
                msg._link_id = buf[-SIGNATURE_BLOCK_BYTES]  # type: ignore[attr-defined]
                self.stats.signed += 1
                return True
            return self._reject(reason, kind)
        if kind == "SETUP_SIGNING":
            return True  # `handle` decides who may set the key, and counts refusals
        if not self.required or kind in ALWAYS_UNSIGNED or (
                kind in READ_ONLY and int(self.params.get("SIGN_UNSIGNED_RO")) == 1):
            self.stats.unsigned += 1
            return True
        return self._reject("unsigned", kind)

    def _verify(self, buf: bytes, msg: object, link: int) -> str | None:
        """None if the signature is good and the frame fresh; else why not."""
        if self.key is None:
            # Signed by someone while we have no key: nothing to check it against. Obeyed
            # only when signing is not required, as an unsigned frame would be.
            return "no_key" if self.required else None
        if len(buf) < SIGNATURE_BLOCK_BYTES + 12:
            return "bad_signature"
        link_id = buf[-SIGNATURE_BLOCK_BYTES]
        stamp = int.from_bytes(buf[-12:-6], "little")
        expected = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, buf[-6:]):
            return "bad_signature"
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        last = self.streams.get(stream)
        if last is not None:
            if stamp <= last:
                return "replayed"
        else:
            if stamp + NEW_STREAM_WINDOW_TICKS < self.timestamp:
                return "old_stream"
            if len(self.streams) >= MAX_STREAMS:
                return "streams_full"
        self.streams[stream] = stamp
        self.timestamp = max(self.timestamp, stamp)
        return None

    def _reject(self, reason: str, kind: str) -> bool:
        self.stats.rejected[reason] += 1
        self.stats.rejected_types[kind] += 1
        return False

    # -------------------------------------------------------- SETUP_SIGNING
    def handle(self, msg: object, link: int) -> bool:
        """SETUP_SIGNING, after `accept`: True when the message was one (handled here)."""
        if msg.get_type() != "SETUP_SIGNING":  # type: ignore[attr-defined]
            return False
        if msg.target_system != self.system_id:  # type: ignore[attr-defined]
            return True
        signed = bool(getattr(msg, "_signed", False)) and self.key is not None
        first_over_trusted = self.key is None and self.trusted[link]
        if not (signed or first_over_trusted):
            self._reject("setup", "SETUP_SIGNING")
            self._statustext(M.MAV_SEVERITY_WARNING,
                             "Signing: key change needs a signed link")
            return True
        if not self.config.key_writable:
            self._reject("setup", "SETUP_SIGNING")
            self._statustext(M.MAV_SEVERITY_WARNING, "Signing: key is fixed by the config")
            return True
        key = bytes(msg.secret_key)  # type: ignore[attr-defined]
        initial = int(msg.initial_timestamp)  # type: ignore[attr-defined]
        disable = key == bytes(KEY_BYTES) and initial == 0
        if initial > TIMESTAMP_MAX:
            # uint64 on the wire, 6 bytes in every signature: beyond them no frame could
            # be signed again (pymavlink's pack raises), so the key is not taken
            self._reject("setup", "SETUP_SIGNING")
            self._statustext(M.MAV_SEVERITY_WARNING,
                             "Signing: initial timestamp beyond 48 bits, key not set")
            return True
        try:
            self._store_key(None if disable else key)
        except StateWriteError as e:
            self._statustext(M.MAV_SEVERITY_ERROR, f"Signing: key not saved: {e.reason}")
            return True
        self._set_key(None if disable else key, initial)
        self._save_timestamp()
        self._statustext(M.MAV_SEVERITY_NOTICE,
                         "Signing disabled" if disable else "Signing key set")
        return True

    def _store_key(self, key: bytes | None) -> None:
        path = self.config.key_path
        if path is None:
            return  # in memory only (tests, a boat without a state directory)
        try:
            if key is None:
                path.unlink(missing_ok=True)
                return
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:  # a directory in its place, a read-only state directory
            raise StateWriteError(path, e.strerror or str(e)) from None
        write_state(path, key.hex().encode() + b"\n", keep_backup=False)

    # -------------------------------------------------------------- upkeep
    def update(self, now_s: float) -> None:
        """Save the timestamp when it has moved on, forget dead streams, report refusals."""
        if self.active and self.timestamp - self._saved_ticks >= SAVE_ADVANCE_TICKS:
            self._save_timestamp()
        if now_s >= self._next_prune_s:
            self._next_prune_s = now_s + PRUNE_EVERY_S
            self.timestamp = max(self.timestamp, self.now_ticks())
            oldest = self.timestamp - NEW_STREAM_WINDOW_TICKS
            for stream in [s for s, stamp in self.streams.items() if stamp < oldest]:
                del self.streams[stream]
        total = self.stats.rejected_total
        if total > self._reported_total and now_s >= self._next_notice_s:
            new = total - self._reported_total
            self._reported_total = total
            self._next_notice_s = now_s + NOTICE_EVERY_S
            self._statustext(M.MAV_SEVERITY_WARNING,
                             f"Signing: ignored {new} msg(s), {total} in all")

    def _save_timestamp(self) -> None:
        self._saved_ticks = self.timestamp
        path = self.config.timestamp_path
        if path is None:
            return
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_state(path, f"{self.timestamp}\n".encode(), keep_backup=False)
        except (StateWriteError, OSError) as e:
            log.warning("signing timestamp not saved: %s", e)
