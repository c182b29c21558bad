"""The CAN boards' parameters, apart from the driver so the catalog need not load DSDL."""

from __future__ import annotations

from params import ParamDef, ParamType

PARAMS = (
    ParamDef("CAN_NODE_ID", ParamType.INT32, 10, 1, 125, "",
             "The companion's own DroneCAN node id.", reboot_required=True),
    ParamDef("CAN_GPS_NODE", ParamType.INT32, 0, 0, 127, "",
             "DroneCAN node id of the GNSS board; 0 accepts Fix2 from any node.",
             reboot_required=True),
    ParamDef("CAN_MAG_NODE", ParamType.INT32, 0, 0, 127, "",
             "DroneCAN node id of the compass board; 0 accepts any.", reboot_required=True),
    ParamDef("CAN_IMU_NODE", ParamType.INT32, 0, 0, 127, "",
             "DroneCAN node id of the IMU board; 0 accepts any.", reboot_required=True),
    ParamDef("CAN_ESC_NODE", ParamType.INT32, 0, 0, 127, "",
             "DroneCAN node id of the thruster (ESC) board, watched for the motor-outputs "
             "health bit; 0 watches none.", reboot_required=True),
    ParamDef("CAN_ESC_RATE", ParamType.REAL32, 50.0, 5.0, 400.0, "Hz",
             "Least rate of esc.RawCommand to the thrusters; the ESC board's timeout must "
             "be longer than one period.", reboot_required=True),
    ParamDef("CAN_GPS_RATE", ParamType.REAL32, 2.0, 0.5, 50.0, "Hz",
             "Fix2 rate the GNSS board is set to; 3 missed periods flag the GPS stale.",
             reboot_required=True),
    ParamDef("CAN_MAG_RATE", ParamType.REAL32, 4.0, 1.0, 100.0, "Hz",
             "Compass rate the board is set to; 3 missed periods flag it stale.",
             reboot_required=True),
    ParamDef("CAN_IMU_RATE", ParamType.REAL32, 100.0, 10.0, 1000.0, "Hz",
             "RawIMU rate the board is set to; 3 missed periods flag it stale.",
             reboot_required=True),
)
