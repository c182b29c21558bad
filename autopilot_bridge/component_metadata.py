"""The component-metadata files a GCS downloads, and the message that points to them.

QGroundControl asks the autopilot for COMPONENT_METADATA (falling back to the
deprecated COMPONENT_INFORMATION), downloads the "general" JSON it names over
MAVLink FTP, and from it the parameter JSON (COMP_METADATA_TYPE_PARAMETER), which
gives every parameter its description, units, range, enum values and group.

The files are generated at boot from the vehicle's own parameter declarations, so
they cannot drift from the firmware, and written to a directory the FTP server is
jailed to. The parameter JSON is served xz-compressed (QGC inflates `.xz` by name)
and plain. Each `fileCrc`, and COMPONENT_METADATA's `file_crc`, is MAVLink's CRC32
of the file as served; QGC keys its metadata cache on it, so a firmware whose
parameters change gets a new CRC and is downloaded afresh.
"""

from __future__ import annotations

import json
import lzma
import os
import shutil
import tempfile
import weakref
from collections.abc import Iterable
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.ftp_server import mavlink_crc32
from autopilot_bridge.identity import VERSION
from params.metadata import parameter_metadata_json
from params.registry import ParamDef

SCHEME = "mftp://"
GENERAL_FILE = "general.json"
PARAMETER_FILE = "parameter.json"
PARAMETER_FILE_XZ = "parameter.json.xz"
COMP_METADATA_TYPE_PARAMETER = 1  # MAVLink's COMP_METADATA_TYPE, absent from pymavlink 2.4.50
# Preset 9 with a 64 KiB dictionary: the same 1.6 kB as preset 9's 64 MiB one for a file of
# some kB, in 10 ms and a few MB instead of 200 ms and 674 MB at every boat's start.
XZ_FILTERS = [{"id": lzma.FILTER_LZMA2, "preset": 9, "dict_size": 1 << 16}]


def uri(name: str) -> str:
    """The mftp URI of a served file. QGC keeps the slash of `://` as the path's root,
    so `mftp://general.json` is opened as `/general.json`, the jail's top."""
    return SCHEME + name


class ComponentMetadata:
    """The generated files in `directory`, and their URIs and CRCs."""

    def __init__(self, defs: Iterable[ParamDef], directory: Path) -> None:
        self.directory = directory
        parameter = parameter_metadata_json(defs).encode()
        parameter_xz = lzma.compress(parameter, filters=XZ_FILTERS)
        self.parameter_crc = mavlink_crc32(parameter_xz)
        general = {
            "version": 1,
            "vendorName": "Corral",
            "modelName": "Corral surface vehicle",
            "firmwareVersion": ".".join(str(v) for v in VERSION),
            "metadataTypes": [
                {"type": COMP_METADATA_TYPE_PARAMETER, "uri": uri(PARAMETER_FILE_XZ),
                 "fileCrc": self.parameter_crc},
            ],
        }
        general_bytes = (json.dumps(general, indent=1) + "\n").encode()
        self.general_uri = uri(GENERAL_FILE)
        self.general_crc = mavlink_crc32(general_bytes)
        self.files = {GENERAL_FILE: general_bytes, PARAMETER_FILE: parameter,
                      PARAMETER_FILE_XZ: parameter_xz}
        for name, data in self.files.items():
            _write(directory / name, data)

    @classmethod
    def in_temporary_directory(cls, defs: Iterable[ParamDef]) -> ComponentMetadata:
        """The files in a fresh private directory, removed when this object or the process goes.

        Not the state directory: it holds the parameter file, which FTP must never serve.
        """
        directory = Path(tempfile.mkdtemp(prefix="corral-metadata-"))
        out = cls(defs, directory)
        weakref.finalize(out, shutil.rmtree, directory, True)
        return out

    def component_metadata(self, time_boot_ms: int) -> object:
        return M.MAVLink_component_metadata_message(time_boot_ms, self.general_crc,
                                                    self.general_uri.encode())

    def component_information(self, time_boot_ms: int) -> object:
        """The same file and CRC in the deprecated message, so both answers agree."""
        return M.MAVLink_component_information_message(time_boot_ms, self.general_crc,
                                                       self.general_uri.encode(), 0, b"")


def _write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)
