"""Who the vehicle says it is: system id, autopilot type, version and capabilities.

The autopilot type is a real trade-off, so it is a parameter:

* `MAV_AUTOPILOT` = 0, generic (the honest default). Parameters use byte-wise
  encoding (as PX4 does); MAVSDK decodes custom modes with PX4's layout, so the
  vehicle also accepts PX4-layout modes in DO_SET_MODE; every mission item is a
  mission item (no home at index 0). QGroundControl shows modes through the
  standard-modes microservice only.
* `MAV_AUTOPILOT` = 3, ArduPilot. GCSs apply ArduPilot Rover's conventions: mode
  names from the Rover table, C-cast parameter encoding, and mission item 0 is
  home (uploaded item 0 is replaced by home on download, execution starts at 1).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

from autopilot_bridge.dialect import mavlink
from params import ParamDef, ParamStore, ParamType

AUTOPILOT_GENERIC = mavlink.MAV_AUTOPILOT_GENERIC
AUTOPILOT_ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1

PARAMS = (
    ParamDef("SYSID_THISMAV", ParamType.INT32, 1, 1, 255, "",
             "MAVLink system id of this boat.", reboot_required=True),
    ParamDef("MAV_AUTOPILOT", ParamType.INT32, AUTOPILOT_GENERIC, 0, 3, "",
             "Autopilot type announced in HEARTBEAT; sets mode, parameter and mission "
             "conventions (see the README).", reboot_required=True,
             values=((AUTOPILOT_GENERIC, "Generic"), (AUTOPILOT_ARDUPILOT, "ArduPilot"))),
)

VERSION = (0, 1, 0)


@dataclass(frozen=True)
class Identity:
    system_id: int
    autopilot: int

    @classmethod
    def from_params(cls, params: ParamStore) -> Identity:
        return cls(int(params.get("SYSID_THISMAV")), int(params.get("MAV_AUTOPILOT")))

    @property
    def is_ardupilot(self) -> bool:
        return self.autopilot == AUTOPILOT_ARDUPILOT

    @property
    def param_encoding_bytewise(self) -> bool:
        return not self.is_ardupilot

    @property
    def capabilities(self) -> int:
        caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
                | mavlink.MAV_PROTOCOL_CAPABILITY_FTP)  # read-only, for component metadata
        if self.param_encoding_bytewise:
            caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        else:
            caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        return caps

    def autopilot_version(self) -> mavlink.MAVLink_autopilot_version_message:
        major, minor, patch = VERSION
        sw = (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_DEV
        uid = zlib.crc32(f"corral-{self.system_id}".encode()) | (self.system_id << 32)
        return mavlink.MAVLink_autopilot_version_message(
            self.capabilities, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid, [0] * 18)
