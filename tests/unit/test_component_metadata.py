"""COMPONENT_METADATA and the files behind it, fetched from a whole vehicle over UDP.

The parameter file the vehicle serves must be, byte for byte, the checked-in
docs/parameters.json that `corral params --json` writes; CRCs are checked against
PX4's CRC32 as written out in test_ftp_server.
"""

from __future__ import annotations

import json
import lzma
import struct
from pathlib import Path

import pytest

from autopilot_bridge.dialect import mavlink as M
from params import ParamDef, ParamError, ParamType
from params.metadata import parameter_metadata_json
from tests.unit.test_ftp_server import op, parse
from tests.unit.vehicle_harness import VehicleHarness, of_type

DOCS_JSON = Path(__file__).resolve().parents[2] / "docs" / "parameters.json"


def command_long(command: int, *params: float) -> object:
    p = [*params, *[0.0] * (7 - len(params))]
    return M.MAVLink_command_long_message(1, 1, command, 0, *p)


def px4_crc32(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc


def ftp(h: VehicleHarness, payload: bytes, target: tuple[int, int] = (1, 1)) -> list:
    out = h.deliver(M.MAVLink_file_transfer_protocol_message(0, *target,
                                                             list(payload.ljust(251, b"\0"))))
    return [parse(bytes(m.payload)) for m in of_type(out, "FILE_TRANSFER_PROTOCOL")]


def mftp_download(h: VehicleHarness, uri: str) -> bytes:
    """QGC's way: strip `mftp:/`, OpenFileRO, bursts to the EOF NAK, ResetSessions."""
    assert uri.startswith("mftp://")
    path = uri[len("mftp:/"):]
    [(seq, session, opcode, _, _, _, _, data)] = ftp(
        h, op(M.MAV_FTP_OPCODE_OPENFILERO, 1, data=path.encode()))
    assert opcode == M.MAV_FTP_OPCODE_ACK
    size = struct.unpack("<I", data)[0]
    content = bytearray()
    seq += 1
    while True:
        replies = ftp(h, op(M.MAV_FTP_OPCODE_BURSTREADFILE, seq, session, len(content), 239))
        for rseq, _, ropcode, _, _, _, offset, rdata in replies:
            if ropcode == M.MAV_FTP_OPCODE_NAK:
                assert rdata[0] == M.MAV_FTP_ERR_EOF and len(content) == size
                ftp(h, op(M.MAV_FTP_OPCODE_RESETSESSION, rseq + 1))
                return bytes(content)
            assert offset == len(content)
            content += rdata
            seq = rseq + 1


@pytest.mark.parametrize("autopilot", [M.MAV_AUTOPILOT_GENERIC, M.MAV_AUTOPILOT_ARDUPILOTMEGA])
def test_metadata_is_served_under_either_identity_with_crcs_that_match(autopilot: int) -> None:
    with VehicleHarness(autopilot=autopilot) as h:
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        [version] = of_type(out, "AUTOPILOT_VERSION")
        assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_COMPONENT_METADATA))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_ACCEPTED]
        [meta] = of_type(out, "COMPONENT_METADATA")
        out = h.deliver(command_long(M.MAV_CMD_REQUEST_MESSAGE,
                                     M.MAVLINK_MSG_ID_COMPONENT_INFORMATION))
        [info] = of_type(out, "COMPONENT_INFORMATION")
        assert (info.general_metadata_uri, info.general_metadata_file_crc) == \
            (meta.uri, meta.file_crc)

        general_bytes = mftp_download(h, meta.uri)
        assert px4_crc32(general_bytes) == meta.file_crc
        general = json.loads(general_bytes)
        assert general["version"] == 1
        [param_type] = [t for t in general["metadataTypes"] if t["type"] == 1]
        param_xz = mftp_download(h, param_type["uri"])
        assert px4_crc32(param_xz) == param_type["fileCrc"]
        assert lzma.decompress(param_xz) == DOCS_JSON.read_bytes()
        plain = mftp_download(h, param_type["uri"].removesuffix(".xz"))
        assert plain == DOCS_JSON.read_bytes()


def test_every_parameter_has_a_group_and_floats_their_decimal_places() -> None:
    doc = json.loads(DOCS_JSON.read_text())
    groups = {p["name"]: p["group"] for p in doc["parameters"]}
    assert groups["WP_SPEED"] == "Waypoints" and groups["SYSID_THISMAV"] == "MAVLink"
    assert "Misc" not in groups.values() and all(groups.values())
    places = {p["name"]: p.get("decimalPlaces") for p in doc["parameters"]}
    assert places["ATC_SPD_FF"] == 2 and places["WP_SPEED"] == 1
    assert places["SYSID_THISMAV"] is None  # integers need none


def test_ftp_to_another_system_or_component_gets_no_answer() -> None:
    with VehicleHarness() as h:
        request = op(M.MAV_FTP_OPCODE_NONE)
        assert ftp(h, request, target=(2, 1)) == []
        assert ftp(h, request, target=(1, 154)) == []
        assert len(ftp(h, request, target=(1, 0))) == 1


def test_declared_group_places_and_increment_win_and_bad_ones_are_refused() -> None:
    declared = ParamDef("WP_TEST", ParamType.REAL32, 0.5, 0.0, 1.0, "m", "A test value.",
                        group="Docking", decimal_places=3, increment=0.05)
    [entry] = json.loads(parameter_metadata_json([declared]))["parameters"]
    assert (entry["group"], entry["decimalPlaces"], entry["increment"]) == ("Docking", 3, 0.05)
    derived = ParamDef("ZZ_NEW", ParamType.REAL32, 0.125, 0.0, 2.5, "", "A new owner's value.")
    [entry] = json.loads(parameter_metadata_json([derived]))["parameters"]
    assert (entry["group"], entry["decimalPlaces"]) == ("ZZ", 3)  # an unknown prefix: itself
    assert "increment" not in entry
    for bad in (dict(decimal_places=-1), dict(increment=0.0), dict(increment=float("nan"))):
        with pytest.raises(ParamError):
            ParamDef("WP_BAD", ParamType.REAL32, 0.5, 0.0, 1.0, "", "Bad.",
                     **bad).check_declaration()  # type: ignore[arg-type]
