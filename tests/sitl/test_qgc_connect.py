"""A pymavlink ground station connects to `corral sim` the way QGroundControl does.

QGC's InitialConnectStateMachine (src/Vehicle/InitialConnectStateMachine.cc) runs:
AUTOPILOT_VERSION by REQUEST_MESSAGE; the standard modes (StandardModes.cc:
AVAILABLE_MODES by REQUEST_MESSAGE); component information (ComponentInformation-
Manager.cc: COMPONENT_METADATA, else COMPONENT_INFORMATION, then the general JSON
and the files it names over MAVLink FTP); then the parameters by list. The FTP
downloads here are made by pymavlink's own client (`pymavlink.mavftp.MAVFTP`), not
by code of ours. Then the boat is armed and disarmed and EXTENDED_SYS_STATE watched,
which is where QGC takes "flying" from for a non-ArduPilot vehicle.
"""

from __future__ import annotations

import io
import json
import lzma
from pathlib import Path

import pytest
from pymavlink.mavftp import MAVFTP, FtpError

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from mission.gcs_client import Gcs
from params.catalog import all_params
from sim.link_emulator import ImpairmentSpec, LinkEmulator
from tests.sitl.sim_process import SimProcess
from tests.unit.test_component_metadata import px4_crc32

QGC_MODE_NAMES = ["Manual", "Hold", "Loiter", "Dock", "Auto", "RTL", "Guided"]


def mftp_get(ftp: MAVFTP, uri: str) -> bytes:
    """Download `uri` as QGC's FTPManager::_parseURI reads it (the path keeps the `/`)."""
    assert uri.startswith("mftp://")
    got: list[bytes] = []
    ftp.cmd_get([uri[len("mftp:/"):]], callback=lambda fh: got.append(fh.read()))
    result = ftp.process_ftp_reply("OpenFileRO", timeout=10)
    assert result.error_code == FtpError.Success, result.error_code
    [data] = got
    return data


def request(gcs: Gcs, msg_id: int, *params: float, kind: str):  # type: ignore[no-untyped-def]
    mark = gcs.mark()
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id, *params) == M.MAV_RESULT_ACCEPTED
    return gcs.recv(kind, 3.0, since=mark)


@pytest.mark.parametrize("identity", [M.MAV_AUTOPILOT_GENERIC, M.MAV_AUTOPILOT_ARDUPILOTMEGA])
def test_qgc_connect_sequence(state_dir: Path, port: int, identity: int) -> None:
    if identity == M.MAV_AUTOPILOT_ARDUPILOTMEGA:
        (state_dir / "boat-1").mkdir(parents=True)
        (state_dir / "boat-1" / "params.parm").write_text("MAV_AUTOPILOT 3\n")
    with SimProcess(state_dir, port) as sim:
        gcs = Gcs(port)
        try:
            hb = gcs.heartbeat(15.0)
            assert hb is not None and hb.autopilot == identity, sim.log()
            assert gcs.wait_ready(), sim.log()
            connect_like_qgc(gcs, identity)
        finally:
            gcs.close()


def connect_like_qgc(gcs: Gcs, identity: int) -> None:
    version = request(gcs, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, kind="AUTOPILOT_VERSION")
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2

    modes = []
    for index in range(1, len(QGC_MODE_NAMES) + 1):
        mode = request(gcs, M.MAVLINK_MSG_ID_AVAILABLE_MODES, index, kind="AVAILABLE_MODES")
        assert (mode.mode_index, mode.number_modes) == (index, len(QGC_MODE_NAMES))
        modes.append(mode)
    assert [m.mode_name for m in modes] == QGC_MODE_NAMES
    assert {m.standard_mode for m in modes} == {
        M.MAV_STANDARD_MODE_NON_STANDARD, M.MAV_STANDARD_MODE_MISSION,
        M.MAV_STANDARD_MODE_SAFE_RECOVERY}

    meta = request(gcs, M.MAVLINK_MSG_ID_COMPONENT_METADATA, kind="COMPONENT_METADATA")
    info = request(gcs, M.MAVLINK_MSG_ID_COMPONENT_INFORMATION, kind="COMPONENT_INFORMATION")
    assert meta.uri.startswith("mftp://")
    assert (info.general_metadata_uri, info.general_metadata_file_crc) == \
        (meta.uri, meta.file_crc)

    ftp = MAVFTP(gcs.conn, target_system=1, target_component=1)
    listing = ftp.cmd_list(["/"])
    assert listing.error_code == FtpError.Success
    assert sorted(e.name for e in listing.directory_listing) == [
        "general.json", "parameter.json", "parameter.json.xz"]
    general_bytes = mftp_get(ftp, meta.uri)
    assert px4_crc32(general_bytes) == meta.file_crc
    general = json.loads(general_bytes)
    [param_type] = [t for t in general["metadataTypes"] if t["type"] == 1]
    param_xz = mftp_get(ftp, param_type["uri"])
    assert px4_crc32(param_xz) == param_type["fileCrc"]
    metadata = {p["name"]: p for p in json.load(io.BytesIO(lzma.decompress(param_xz)))
                ["parameters"]}

    params = gcs.params()
    names = {p.param_id for p in params.values()}
    assert len(params) == len(all_params()) == params[0].param_count
    assert names == set(metadata)  # every parameter QGC lists has its metadata
    assert all(metadata[n]["group"] and metadata[n]["longDesc"] for n in names)

    expected_armed = (M.MAV_LANDED_STATE_UNDEFINED if identity == M.MAV_AUTOPILOT_ARDUPILOTMEGA
                      else M.MAV_LANDED_STATE_IN_AIR)
    expected_disarmed = (M.MAV_LANDED_STATE_UNDEFINED
                         if identity == M.MAV_AUTOPILOT_ARDUPILOTMEGA
                         else M.MAV_LANDED_STATE_ON_GROUND)
    assert gcs.recv("EXTENDED_SYS_STATE", 3.0).landed_state == expected_disarmed
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert gcs.recv("EXTENDED_SYS_STATE", 3.0).landed_state == expected_armed
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3.0,
                    lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert gcs.recv("EXTENDED_SYS_STATE", 3.0).landed_state == expected_disarmed


def test_metadata_download_survives_a_lossy_radio(state_dir: Path, port: int) -> None:
    """10 % loss, duplicates and reordering both ways: pymavlink's client fills the gaps
    (ReadFile) and retries, and both files still arrive with the CRCs announced."""
    bad = ImpairmentSpec(loss=0.1, duplicate=0.03, reorder=0.05, delay_s=0.005,
                         jitter_s=0.003)
    with LinkEmulator(port, bad, bad, seed=7, clock=WallClock()) as emu, \
            SimProcess(state_dir, emu.vehicle_port) as sim:
        gcs = Gcs(port)
        try:
            assert gcs.heartbeat(15.0) is not None, sim.log()
            meta = None
            for _ in range(5):  # the request or its answer may be lost
                mark = gcs.mark()
                gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_COMPONENT_METADATA)
                meta = gcs.recv("COMPONENT_METADATA", 1.0, since=mark)
                if meta is not None:
                    break
            assert meta is not None
            ftp = MAVFTP(gcs.conn, target_system=1, target_component=1)
            general_bytes = mftp_get(ftp, meta.uri)
            assert px4_crc32(general_bytes) == meta.file_crc
            [param_type] = [t for t in json.loads(general_bytes)["metadataTypes"]
                            if t["type"] == 1]
            param_xz = mftp_get(ftp, param_type["uri"])
            assert px4_crc32(param_xz) == param_type["fileCrc"]
            assert emu.to_gcs.stats.lost > 0 and emu.to_vehicle.stats.lost > 0
        finally:
            gcs.close()
