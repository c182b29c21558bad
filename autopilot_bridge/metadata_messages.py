"""COMPONENT_METADATA (397) and COMPONENT_INFORMATION (395), which pymavlink 2.4.50 lacks.

Both are in MAVLink's common.xml, but the pymavlink release we use dropped them from
every dialect. They are defined here in pymavlink's own message shape and registered
in the dialect's `mavlink_map` (see `dialect.py`), so our frames and a pymavlink
ground station's parser agree. The wire layout is the spec's (fields in size order);
`crc_extra` is what pymavlink's generator computes from that field list
(`generator.mavparse.message_checksum`): 182 and 0, as in the C headers MAVLink ships.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import all as _all

MAVLINK_MSG_ID_COMPONENT_INFORMATION = 395
MAVLINK_MSG_ID_COMPONENT_METADATA = 397
URI_LEN = 100


def _text(raw: bytes) -> str:
    return raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")


class MAVLink_component_metadata_message(_all.MAVLink_message):
    """The MAVLink FTP URI and CRC32 of a component's general metadata file."""

    id = MAVLINK_MSG_ID_COMPONENT_METADATA
    msgname = "COMPONENT_METADATA"
    fieldnames = ["time_boot_ms", "file_crc", "uri"]
    ordered_fieldnames = ["time_boot_ms", "file_crc", "uri"]
    fieldtypes = ["uint32_t", "uint32_t", "char"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIc")
    orders = [0, 1, 2]
    lengths = [1, 1, 1]
    array_lengths = [0, 0, URI_LEN]
    crc_extra = 182
    unpacker = struct.Struct(f"<II{URI_LEN}s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, file_crc: int, uri: bytes) -> None:
        _all.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms = time_boot_ms
        self.file_crc = file_crc
        self._uri_raw = uri
        self.uri = _text(uri)

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra,
                          self.unpacker.pack(self.time_boot_ms, self.file_crc, self._uri_raw),
                          force_mavlink1=force_mavlink1)


class MAVLink_component_information_message(_all.MAVLink_message):
    """The deprecated form of COMPONENT_METADATA, which QGC still asks for as a fallback."""

    id = MAVLINK_MSG_ID_COMPONENT_INFORMATION
    msgname = "COMPONENT_INFORMATION"
    fieldnames = ["time_boot_ms", "general_metadata_file_crc", "general_metadata_uri",
                  "peripherals_metadata_file_crc", "peripherals_metadata_uri"]
    ordered_fieldnames = ["time_boot_ms", "general_metadata_file_crc",
                          "peripherals_metadata_file_crc", "general_metadata_uri",
                          "peripherals_metadata_uri"]
    fieldtypes = ["uint32_t", "uint32_t", "char", "uint32_t", "char"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIIcc")
    orders = [0, 1, 3, 2, 4]
    lengths = [1, 1, 1, 1, 1]
    array_lengths = [0, 0, 0, URI_LEN, URI_LEN]
    crc_extra = 0
    unpacker = struct.Struct(f"<III{URI_LEN}s{URI_LEN}s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, general_metadata_file_crc: int,
                 general_metadata_uri: bytes, peripherals_metadata_file_crc: int,
                 peripherals_metadata_uri: bytes) -> None:
        _all.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms = time_boot_ms
        self.general_metadata_file_crc = general_metadata_file_crc
        self._general_metadata_uri_raw = general_metadata_uri
        self.general_metadata_uri = _text(general_metadata_uri)
        self.peripherals_metadata_file_crc = peripherals_metadata_file_crc
        self._peripherals_metadata_uri_raw = peripherals_metadata_uri
        self.peripherals_metadata_uri = _text(peripherals_metadata_uri)

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.time_boot_ms, self.general_metadata_file_crc,
            self.peripherals_metadata_file_crc, self._general_metadata_uri_raw,
            self._peripherals_metadata_uri_raw), force_mavlink1=force_mavlink1)


def register(module: Any) -> None:
    """Add both messages to a pymavlink dialect module, unless it already has them."""
    for cls in (MAVLink_component_information_message, MAVLink_component_metadata_message):
        name = f"MAVLINK_MSG_ID_{cls.msgname}"
        if cls.id in module.mavlink_map:
            continue
        setattr(module, name, cls.id)
        setattr(module, cls.__name__, cls)
        module.mavlink_map[cls.id] = cls
