"""Signing against garbage: timestamps beyond the 6 bytes a signature carries, and a key
file that cannot be removed. Each case failed before its fix by raising out of the loop."""

from __future__ import annotations

import hashlib
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import LinkSpec
from autopilot_bridge.signing import KEY_FILE, TIMESTAMP_FILE, Signing, SigningConfig
from companion.clock import SimClock
from params import ParamStore
from params.catalog import all_params
from tests.unit.test_signing import KEY, UTC_TICKS, UTC_US, heard, setup_signing, signer

LOOPBACK = [LinkSpec("udpin", "127.0.0.1", 14550)]


def signing(tmp_path: Path, said: list[str]) -> Signing:
    return Signing(ParamStore(all_params()), 1, 1, SimClock(), LOOPBACK,
                   SigningConfig.for_state_dir(tmp_path, unix_us=lambda: UTC_US),
                   lambda sev, text: said.append(text))


def heartbeat() -> object:
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC,
                                       0, 0, 0, 3)


def signature_ok(frame: bytes, key: bytes) -> bool:
    """The MAVLink guide's check: SHA-256(key + frame up to the signature), first 6 bytes."""
    return hashlib.sha256(key + frame[:-6]).digest()[:6] == frame[-6:]


def test_a_setup_signing_with_a_timestamp_beyond_48_bits_is_refused_and_telemetry_flows(
        tmp_path: Path) -> None:
    said: list[str] = []
    s = signing(tmp_path, said)
    msg = heard(setup_signing(KEY, 2**64 - 1).pack(M.MAVLink(None, srcSystem=255,
                                                             srcComponent=190)))
    assert s.accept(msg, 0) and s.handle(msg, 0)
    assert not s.active and not (tmp_path / KEY_FILE).exists()
    assert s.stats.rejected["setup"] == 1 and "48 bits" in said[-1]
    s.pack(heartbeat(), 0)  # raised struct.error on every frame before
    ok = heard(setup_signing(KEY).pack(M.MAVLink(None, srcSystem=255, srcComponent=190)))
    s.handle(ok, 0)
    frame = bytes(s.pack(heartbeat(), 0))
    assert s.active and signature_ok(frame, KEY)
    assert int.from_bytes(frame[-12:-6], "little") >= UTC_TICKS


def test_a_timestamp_file_beyond_48_bits_is_unreadable_and_utc_sets_the_start(
        tmp_path: Path) -> None:
    (tmp_path / KEY_FILE).write_text(KEY.hex() + "\n")
    (tmp_path / TIMESTAMP_FILE).write_text(f"{2**70}\n")
    s = signing(tmp_path, [])
    frame = bytes(s.pack(heartbeat(), 0))  # raised struct.error before
    assert signature_ok(frame, KEY)
    stamp = int.from_bytes(frame[-12:-6], "little")
    assert UTC_TICKS <= stamp < UTC_TICKS + 100_000  # UTC, not a wrapped 2**70


def test_disabling_signing_when_the_key_file_cannot_be_removed_keeps_the_key(
        tmp_path: Path) -> None:
    (tmp_path / KEY_FILE).write_text(KEY.hex() + "\n")
    said: list[str] = []
    s = signing(tmp_path, said)
    (tmp_path / KEY_FILE).unlink()
    (tmp_path / KEY_FILE).mkdir()  # something put a directory in its place
    (tmp_path / KEY_FILE / "x").write_text("x")
    off = heard(setup_signing(bytes(32), 0).pack(signer(KEY, UTC_TICKS + 1)))
    assert s.accept(off, 0) and s.handle(off, 0)  # raised IsADirectoryError before
    assert s.active and said[-1].startswith("Signing: key not saved")
    assert signature_ok(bytes(s.pack(heartbeat(), 0)), KEY)


def test_a_utc_clock_past_the_48_bit_range_does_not_break_every_frame(tmp_path: Path) -> None:
    (tmp_path / KEY_FILE).write_text(KEY.hex() + "\n")
    year_2110_us = 4_417_977_600 * 1_000_000
    s = Signing(ParamStore(all_params()), 1, 1, SimClock(), LOOPBACK,
                SigningConfig.for_state_dir(tmp_path, unix_us=lambda: year_2110_us),
                lambda sev, text: None)
    frame = bytes(s.pack(heartbeat(), 0))  # raised struct.error before
    assert signature_ok(frame, KEY)
    # the first good signed frame heard sets the clock, as after any restart
    gcs_frame = heartbeat().pack(signer(KEY, UTC_TICKS))
    assert s.accept(heard(gcs_frame), 0)
    assert int.from_bytes(bytes(s.pack(heartbeat(), 0))[-12:-6], "little") > UTC_TICKS
