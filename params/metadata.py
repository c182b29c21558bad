"""The parameters in MAVLink's component-metadata parameter schema, which QGC reads.

One function, used twice: `corral params --json` writes it to docs/parameters.json,
and the vehicle serves the same document over MAVLink FTP (COMP_METADATA_TYPE_PARAMETER).
The schema's keys are QGC's (`name`, `type`, `shortDesc`, `longDesc`, `units`, `min`,
`max`, `default`, `decimalPlaces`, `increment`, `rebootRequired`, `group`, `values`).
"""

from __future__ import annotations

import json
from collections.abc import Iterable

from params.registry import ParamDef, ParamType

#: Group names for the name prefixes the catalog uses; another prefix is its own group.
GROUPS: dict[str, str] = {
    "ARMING": "Arming",
    "ATC": "Steering and speed control",
    "CAM": "Camera",
    "CAN": "CAN boards",
    "CHAIN": "Chain formation",
    "FENCE": "Geofence",
    "DIST": "Disturbance rejection",
    "DOCK": "Docking",
    "FS": "Failsafes",
    "KF": "IMU Kalman filter",
    "LOIT": "Loiter",
    "MANUAL": "Manual",
    "MAV": "MAVLink",
    "MOT": "Motors",
    "SIGN": "MAVLink signing",
    "SYSID": "MAVLink",
    "WP": "Waypoints",
}

MAX_DECIMAL_PLACES = 6


def group_of(d: ParamDef) -> str:
    """The declared group, or the one its name's prefix (up to the first `_`) names."""
    if d.group:
        return d.group
    prefix = d.name.split("_", 1)[0]
    return GROUPS.get(prefix, prefix)


def decimal_places(d: ParamDef) -> int:
    """Declared, or the fewest digits that show the default and the limits exactly (≥ 1)."""
    if d.decimal_places is not None:
        return d.decimal_places
    if d.type is ParamType.INT32:
        return 0
    needed = 1
    for v in (d.default, d.min, d.max):
        text = f"{float(v):.{MAX_DECIMAL_PLACES}f}".rstrip("0")
        needed = max(needed, len(text.split(".")[1]))
    return needed


def entry(d: ParamDef) -> dict[str, object]:
    out: dict[str, object] = {
        "name": d.name,
        "type": "Int32" if d.type is ParamType.INT32 else "Float",
        "shortDesc": d.description.split(".")[0].split(":")[0][:80],
        "longDesc": d.description,
        "default": d.default, "min": d.min, "max": d.max,
        "rebootRequired": d.reboot_required,
        "group": group_of(d),
    }
    if d.type is ParamType.REAL32:
        out["decimalPlaces"] = decimal_places(d)
    if d.increment is not None:
        out["increment"] = d.increment
    if d.units:
        out["units"] = d.units
    if d.values:
        out["values"] = [{"value": v, "description": label} for v, label in d.values]
    return out


def parameter_metadata_json(defs: Iterable[ParamDef]) -> str:
    """The parameter metadata document (version 1), one entry per declaration, in order."""
    return json.dumps({"version": 1, "parameters": [entry(d) for d in defs]}, indent=1) + "\n"
