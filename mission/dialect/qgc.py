"""QGroundControl mission-command metadata (its MavCmdInfo JSON) for the chain-formation
commands, built from `corral.xml` so QGC's plan editor offers the steps with the dialect's
labels, units and choices.

    python -m mission.dialect.qgc        # rewrite docs/qgc-mission-commands.json
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

from mission.dialect.spec import CommandSpec, ParamSpec, commands, enums

JSON_PATH = Path(__file__).resolve().parents[2] / "docs" / "qgc-mission-commands.json"
CATEGORY = "Chain formation"
# MAVLink units as QGC's own MavCmdInfoCommon.json spells them.
QGC_UNITS = {"s": "seconds", "m": "meters", "m/s": "m/s", "deg": "degrees"}
DECIMAL_PLACES = {"s": 0, "m": 1, "m/s": 2, "deg": 1}


def friendly_name(spec: CommandSpec) -> str:
    """MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET -> "Hold dock target"."""
    words = re.sub(r"^MAV_CMD_CORRAL_(NAV_)?", "", spec.name).replace("_", " ").lower()
    return words[:1].upper() + words[1:]


def _first_sentence(text: str) -> str:
    return text.split(". ")[0].rstrip(".") + "."


def _param(p: ParamSpec) -> dict[str, object]:
    out: dict[str, object] = {"label": p.label + ":"}
    if p.units:
        out["units"] = QGC_UNITS[p.units]
    if p.nan_allowed:
        out["nanUnchanged"] = True  # QGC's "leave unset" checkbox, sent as NaN
        out["default"] = None  # JSON null: QGC reads it as NaN where nanUnchanged is set
    else:
        # A param with no declared default (a target system id) starts at its minimum,
        # so the editor never offers a value the upload would refuse.
        default = min(max(p.default, p.min_value), p.max_value)
        out["default"] = int(default) if default == int(default) else default
    if p.enum:
        entries = enums()[p.enum].entries
        prefix = p.enum + "_"
        out["enumStrings"] = ",".join(n.removeprefix(prefix).capitalize() for _, n, _ in entries)
        out["enumValues"] = ",".join(str(v) for v, _, _ in entries)
    places = 0 if p.whole or p.enum else DECIMAL_PLACES.get(p.units, 2)
    out["decimalPlaces"] = places
    if math.isfinite(p.min_value):
        out["min"] = p.min_value
    if math.isfinite(p.max_value):
        out["max"] = p.max_value
    return out


def command_info(spec: CommandSpec) -> dict[str, object]:
    info: dict[str, object] = {
        "id": spec.id,
        "rawName": spec.name,
        "friendlyName": friendly_name(spec),
        "description": _first_sentence(spec.description),
        "specifiesCoordinate": spec.has_location,
        "friendlyEdit": True,
        "category": CATEGORY,
    }
    for p in spec.params:
        if p.index <= 4:  # 5-7 are the coordinate QGC edits on the map
            info[f"param{p.index}"] = _param(p)
    return info


def mav_cmd_info() -> dict[str, object]:
    return {"version": 1, "mavCmdInfo": [command_info(c) for c in commands()]}


def render() -> str:
    return json.dumps(mav_cmd_info(), indent=4) + "\n"


def main() -> int:
    JSON_PATH.write_text(render(), encoding="utf-8")
    print(f"wrote {JSON_PATH}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
