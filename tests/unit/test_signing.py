"""MAVLink 2 signing: the gate judged by what reaches the autopilot and what goes over the wire.

Signatures are checked against a hand computation (SHA-256 of key + frame, first 6 bytes,
as the MAVLink guide defines it) and against pymavlink's own checker, never against
the module itself.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import LinkSpec
from autopilot_bridge.signing import (
    KEY_FILE,
    TICKS_PER_S,
    TIMESTAMP_FILE,
    Signing,
    SigningConfig,
    SigningKeyError,
    parse_key,
)
from companion.autopilot import FORCE_MAGIC
from companion.clock import SimClock
from params import ParamStore
from params.catalog import all_params
from tests.unit.vehicle_harness import GCS, VehicleHarness, of_type

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
# 2026-01-01 00:00:00 UTC; in signing units that is (1767225600 - 1420070400) s × 1e5.
UTC_US = 1_767_225_600 * 1_000_000
UTC_TICKS = (1_767_225_600 - 1_420_070_400) * 100_000


def arm(value: int = 1) -> object:
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                          value, FORCE_MAGIC, 0, 0, 0, 0, 0)


def signer(key: bytes, timestamp: int, link_id: int = 0) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return mav


def heard(frame: bytes) -> object:
    """A frame as the router would hand it over: parsed by a parser without a key."""
    return M.MAVLink(None).parse_char(frame)


def config(tmp_path: Path, key: bytes | None = KEY) -> SigningConfig:
    if key is not None:
        (tmp_path / KEY_FILE).write_text(key.hex() + "\n")
    return SigningConfig.for_state_dir(tmp_path, unix_us=lambda: UTC_US)


def required(tmp_path: Path, key: bytes | None = KEY) -> VehicleHarness:
    return VehicleHarness(signing=config(tmp_path, key), extra_params={"SIGN_REQUIRE": 1})


def acks(out: list) -> list[int]:
    return [a.result for a in of_type(out, "COMMAND_ACK")]


def deliver_frame(h: VehicleHarness, frame: bytes, dt_s: float = 0.0) -> list:
    h.clock.advance(dt_s)
    h.vehicle.handle(heard(frame), 0)
    h.vehicle.update()
    return h.received()


def test_required_signing_refuses_unsigned_arm_accepts_signed_and_rejects_its_replay(
        tmp_path: Path) -> None:
    with required(tmp_path) as h:
        out = h.deliver(arm())  # the harness's GCS does not sign
        assert acks(out) == [] and not h.autopilot.armed
        assert h.vehicle.signing.stats.rejected["unsigned"] == 1
        assert h.vehicle.signing.stats.rejected_types["COMMAND_LONG"] == 1

        gcs = signer(KEY, UTC_TICKS + 5)
        signed_arm = arm().pack(gcs)
        assert acks(deliver_frame(h, signed_arm)) == [M.MAV_RESULT_ACCEPTED]
        assert h.autopilot.armed
        assert acks(deliver_frame(h, arm(0).pack(gcs))) == [M.MAV_RESULT_ACCEPTED]
        assert not h.autopilot.armed

        out = deliver_frame(h, signed_arm)  # the very bytes again: a replay
        assert acks(out) == [] and not h.autopilot.armed
        assert h.vehicle.signing.stats.rejected["replayed"] == 1


def test_wrong_key_and_tampered_frames_are_ignored_and_counted(tmp_path: Path) -> None:
    with required(tmp_path) as h:
        out = deliver_frame(h, arm().pack(signer(OTHER_KEY, UTC_TICKS)))
        assert acks(out) == [] and not h.autopilot.armed
        good = bytearray(arm().pack(signer(KEY, UTC_TICKS + 1)))
        good[-1] ^= 0x01  # one bit of the signature
        assert acks(deliver_frame(h, bytes(good))) == [] and not h.autopilot.armed
        assert h.vehicle.signing.stats.rejected["bad_signature"] == 2


def test_a_forged_frame_cannot_push_the_stream_timestamp_and_lock_the_gcs_out(
        tmp_path: Path) -> None:
    # pymavlink's own checker records the timestamp before it checks the signature.
    with required(tmp_path) as h:
        deliver_frame(h, arm(0).pack(signer(OTHER_KEY, UTC_TICKS + 10**9)))
        assert acks(deliver_frame(h, arm().pack(signer(KEY, UTC_TICKS)))) == [
            M.MAV_RESULT_ACCEPTED]


def test_a_new_stream_more_than_a_minute_behind_is_refused(tmp_path: Path) -> None:
    with required(tmp_path) as h:
        stale = UTC_TICKS - 61 * TICKS_PER_S
        assert acks(deliver_frame(h, arm().pack(signer(KEY, stale)))) == []
        assert h.vehicle.signing.stats.rejected["old_stream"] == 1
        recent = UTC_TICKS - 59 * TICKS_PER_S
        assert acks(deliver_frame(h, arm().pack(signer(KEY, recent)))) == [
            M.MAV_RESULT_ACCEPTED]


def test_heartbeat_radio_status_and_reads_are_accepted_unsigned_commands_not(
        tmp_path: Path) -> None:
    with required(tmp_path) as h:
        h.deliver(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0,
                                              3))
        h.deliver(M.MAVLink_radio_status_message(200, 180, 90, 10, 5, 0, 0))
        out = h.deliver(M.MAVLink_param_request_read_message(1, 1, b"SIGN_REQUIRE", -1))
        assert [p.param_id for p in of_type(out, "PARAM_VALUE")] == ["SIGN_REQUIRE"]
        out = h.deliver(M.MAVLink_param_set_message(1, 1, b"SIGN_REQUIRE", 0,
                                                    M.MAV_PARAM_TYPE_INT32))
        assert of_type(out, "PARAM_VALUE") == [] and h.vehicle.signing.required
        h.deliver(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4))
        h.deliver(M.MAVLink_manual_control_message(1, 1000, 0, 0, 0, 0))
        h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
        stats = h.vehicle.signing.stats
        assert stats.unsigned == 3
        assert dict(stats.rejected_types) == {"PARAM_SET": 1, "SET_MODE": 1,
                                              "MANUAL_CONTROL": 1, "MISSION_COUNT": 1}
        h.autopilot.params.set("SIGN_UNSIGNED_RO", 0)
        out = h.deliver(M.MAVLink_param_request_read_message(1, 1, b"SIGN_REQUIRE", -1))
        assert of_type(out, "PARAM_VALUE") == []


def test_telemetry_is_signed_per_spec_and_readable_with_and_without_the_key(
        tmp_path: Path) -> None:
    with required(tmp_path) as h:
        h.clock.advance(1.0)
        h.vehicle.statustext(M.MAV_SEVERITY_INFO, "one")
        h.clock.advance(2.0)
        h.vehicle.statustext(M.MAV_SEVERITY_INFO, "two")
        frames = []
        while True:
            try:
                frames.append(h.sock.recv(65536))
            except BlockingIOError:
                break
        assert len(frames) >= 2
        stamps = []
        for frame in frames:
            assert frame[0] == 0xFD and frame[2] & M.MAVLINK_IFLAG_SIGNED
            assert hashlib.sha256(KEY + frame[:-6]).digest()[:6] == frame[-6:]
            assert frame[-13] == 0  # link id: the link's index
            stamps.append(int.from_bytes(frame[-12:-6], "little"))
        assert stamps == sorted(set(stamps))
        # 10 µs units from 2015-01-01 UTC, following the boat's clock (3 s = 300 000 ticks).
        assert stamps[-1] >= UTC_TICKS + 3 * TICKS_PER_S
        unsigned_gcs = M.MAVLink(None)
        keyed_gcs = M.MAVLink(None)
        keyed_gcs.signing.secret_key = KEY
        texts = [unsigned_gcs.parse_char(f).text for f in frames[-2:]]
        assert texts == ["one", "two"]
        assert [keyed_gcs.parse_char(f).get_signed() for f in frames[-2:]] == [True, True]


def test_timestamp_persists_so_a_frame_heard_before_a_restart_is_refused_after(
        tmp_path: Path) -> None:
    gcs = signer(KEY, UTC_TICKS + 20 * TICKS_PER_S)
    signed_arm = arm().pack(gcs)
    with required(tmp_path) as h:
        h.clock.advance(20.0)
        assert acks(deliver_frame(h, signed_arm)) == [M.MAV_RESULT_ACCEPTED]
        saved = int((tmp_path / TIMESTAMP_FILE).read_text())
        assert saved >= UTC_TICKS
    with required(tmp_path) as h:  # the same state directory: a restart
        assert h.vehicle.signing.timestamp >= saved + 120 * TICKS_PER_S
        assert acks(deliver_frame(h, signed_arm)) == [] and not h.autopilot.armed
        assert h.vehicle.signing.stats.rejected["old_stream"] == 1


def setup_signing(key: bytes, timestamp: int = UTC_TICKS, target: int = 1) -> object:
    return M.MAVLink_setup_signing_message(target, 1, list(key), timestamp)


def test_first_setup_over_a_loopback_link_stores_the_key_then_only_signed_changes_it(
        tmp_path: Path) -> None:
    with required(tmp_path, key=None) as h:
        assert acks(h.deliver(arm())) == []  # required without a key: fail closed
        h.deliver(setup_signing(KEY))  # unsigned, but the first, on loopback
        assert parse_key((tmp_path / KEY_FILE).read_text(), "key") == KEY
        assert acks(h.deliver(arm())) == []
        h.deliver(setup_signing(OTHER_KEY))  # unsigned again: refused now
        assert parse_key((tmp_path / KEY_FILE).read_text(), "key") == KEY
        assert h.vehicle.signing.stats.rejected["setup"] == 1
        gcs = signer(KEY, UTC_TICKS + 1)
        deliver_frame(h, setup_signing(OTHER_KEY).pack(gcs))
        assert parse_key((tmp_path / KEY_FILE).read_text(), "key") == OTHER_KEY
        assert acks(deliver_frame(h, arm().pack(gcs))) == []  # the old key no longer works
        new = signer(OTHER_KEY, UTC_TICKS + 2)
        assert acks(deliver_frame(h, arm().pack(new))) == [M.MAV_RESULT_ACCEPTED]
        deliver_frame(h, setup_signing(bytes(32), 0).pack(new))  # all zero: signing off
        assert not (tmp_path / KEY_FILE).exists() and not h.vehicle.signing.active


def test_first_setup_over_a_network_link_is_refused(tmp_path: Path) -> None:
    said: list[str] = []
    params = ParamStore(all_params())
    signing = Signing(params, 1, 1, SimClock(), [LinkSpec("udpin", "0.0.0.0", 14550)],
                      config(tmp_path, key=None), lambda sev, text: said.append(text))
    msg = heard(setup_signing(KEY).pack(M.MAVLink(None, srcSystem=255, srcComponent=190)))
    assert signing.accept(msg, 0) and signing.handle(msg, 0)
    assert not signing.active and not (tmp_path / KEY_FILE).exists()
    assert said == ["Signing: key change needs a signed link"]


def test_a_key_file_named_by_the_config_is_not_changed_by_setup_signing(
        tmp_path: Path) -> None:
    key_file = tmp_path / "fixed.key"
    key_file.write_text("passphrase: boom day\n")
    cfg = SigningConfig.for_state_dir(tmp_path / "state", key_file, unix_us=lambda: UTC_US)
    with VehicleHarness(signing=cfg, extra_params={"SIGN_REQUIRE": 1}) as h:
        assert h.vehicle.signing.key == hashlib.sha256(b"boom day").digest()
        gcs = signer(hashlib.sha256(b"boom day").digest(), UTC_TICKS)
        deliver_frame(h, setup_signing(OTHER_KEY).pack(gcs))
        assert h.vehicle.signing.key == hashlib.sha256(b"boom day").digest()
        assert key_file.read_text() == "passphrase: boom day\n"


@pytest.mark.parametrize("text", ["", "abcd", "zz" * 32, "passphrase:   ", "00" * 33])
def test_a_bad_key_file_is_a_clear_error(tmp_path: Path, text: str) -> None:
    with pytest.raises(SigningKeyError, match=r"key\.txt"):
        parse_key(text, str(tmp_path / "key.txt"))


def test_a_missing_key_file_named_by_the_config_is_an_error(tmp_path: Path) -> None:
    cfg = SigningConfig.for_state_dir(tmp_path, tmp_path / "absent.key")
    with pytest.raises(SigningKeyError, match=r"absent\.key"):
        Signing(ParamStore(all_params()), 1, 1, SimClock(), [], cfg, lambda s, t: None)


def test_streams_out_of_the_window_are_forgotten_without_opening_a_replay(
        tmp_path: Path) -> None:
    with required(tmp_path) as h:
        old_link = signer(KEY, UTC_TICKS, link_id=1)
        old_arm = arm().pack(old_link)
        assert acks(deliver_frame(h, old_arm)) == [M.MAV_RESULT_ACCEPTED]
        for link_id in range(2, 6):  # a GCS reconnecting with a new link id each time
            deliver_frame(h, arm(0).pack(signer(KEY, UTC_TICKS + link_id, link_id)), dt_s=1.0)
        assert len(h.vehicle.signing.streams) == 5
        h.clock.advance(75.0)  # past the one-minute window for every stream
        h.vehicle.update()
        assert h.vehicle.signing.streams == {}
        out = deliver_frame(h, old_arm)  # forgotten, yet its frames stay refused
        assert acks(out) == [] and h.vehicle.signing.stats.rejected["old_stream"] == 1


def test_with_signing_required_only_a_signed_gcs_heartbeat_feeds_the_gcs_failsafe(
        tmp_path: Path) -> None:
    """An unsigned HEARTBEAT still passes the gate (as in ArduPilot), but a spoofer's must
    not keep the GCS-lost failsafe from triggering while the real GCS is gone."""
    with required(tmp_path) as h:
        h.deliver(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0,
                                              3))
        assert h.vehicle.gcs_link.last_heard_s is None
        mav = signer(KEY, UTC_TICKS + 5)
        deliver_frame(h, M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                     0, 0, 0, 3).pack(mav))
        assert h.vehicle.gcs_link.last_heard_s is not None
