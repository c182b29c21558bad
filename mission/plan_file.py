"""QGroundControl's `.plan` file (JSON): a mission of SimpleItems, a geofence of polygons
and circles, and rally points — read and written.

The layout is QGroundControl's (file version 1, mission/geoFence/rallyPoints version 2),
as its `MissionItem::save`/`load` and MAVSDK's `mission_import.cpp` read it: each item's
`params` holds params 1-4, then x, y, z as numbers, with `null` for NaN (JSON has no NaN);
x/y are degrees in the global frames and the plain value in MAV_FRAME_MISSION. Written
latitudes are the item's degE7 over 1e7, which MAVSDK's round(v·1e7) turns back into the
same integer. The chain-formation commands are SimpleItems like any other; QGC shows them
by name given `docs/qgc-mission-commands.json`.

Errors name the JSON field path (`mission.items[3].params[4]`).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot_bridge.dialect import mavlink as M
from mission.formats import (
    MissionFileError,
    from_file_xy,
    read_text,
    to_file_xy,
    write_text,
)
from mission.items import POSITIONED_COMMANDS, MissionItem, MissionType, item
from mission.regions import Region

FILE_VERSION = 1
SECTION_VERSION = 2  # mission, geoFence and rallyPoints
FENCE_SHAPE_VERSION = 1  # each polygon and circle (QGCFencePolygon, QGCFenceCircle)


class PlanFileError(MissionFileError):
    """A .plan that cannot be read or written; says which file and which field."""


@dataclass(frozen=True)
class FencePolygon:
    vertices_lat_lon_deg: tuple[tuple[float, float], ...]
    inclusion: bool = True


@dataclass(frozen=True)
class FenceCircle:
    centre_lat_deg: float
    centre_lon_deg: float
    radius_m: float
    inclusion: bool = True


@dataclass(frozen=True)
class RallyPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


FenceShape = FencePolygon | FenceCircle


@dataclass(frozen=True)
class PlanFile:
    mission: tuple[MissionItem, ...] = ()
    fence: tuple[FenceShape, ...] = ()
    rally: tuple[RallyPoint, ...] = ()
    home_lat_lon_alt: tuple[float, float, float] | None = None
    """QGC's plannedHomePosition; written as the first positioned item's when None."""

    def fence_items(self) -> list[MissionItem]:
        """The fence as MAV_MISSION_TYPE_FENCE items, as QGC and MAVSDK upload it: one
        vertex item per polygon corner (param1 = the vertex count), one item per circle
        (param1 = the radius); autocontinue 0, as MAVSDK's importer makes them."""
        out: list[MissionItem] = []
        for shape in self.fence:
            if isinstance(shape, FencePolygon):
                cmd = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if shape.inclusion
                       else M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
                for lat, lon in shape.vertices_lat_lon_deg:
                    out.append(item(len(out), M.MAV_FRAME_GLOBAL, cmd,
                                    float(len(shape.vertices_lat_lon_deg)),
                                    x=round(lat * 1e7), y=round(lon * 1e7), autocontinue=0,
                                    mission_type=MissionType.FENCE))
            else:
                cmd = (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if shape.inclusion
                       else M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
                out.append(item(len(out), M.MAV_FRAME_GLOBAL, cmd, float(shape.radius_m),
                                x=round(shape.centre_lat_deg * 1e7),
                                y=round(shape.centre_lon_deg * 1e7), autocontinue=0,
                                mission_type=MissionType.FENCE))
        return out

    def rally_items(self) -> list[MissionItem]:
        """Rally points as MAV_MISSION_TYPE_RALLY items (relative-altitude frame)."""
        return [item(k, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_RALLY_POINT,
                     x=round(p.lat_deg * 1e7), y=round(p.lon_deg * 1e7), z=float(p.alt_m),
                     autocontinue=0, mission_type=MissionType.RALLY)
                for k, p in enumerate(self.rally)]


def fence_around(region: Region, inclusion: bool = False) -> FenceShape:
    """The region as a fence shape: an exclusion zone (keep out of the spill) by default."""
    if region.circle is not None:
        c = region.circle
        return FenceCircle(c.centre_lat_deg, c.centre_lon_deg, c.radius_m, inclusion)
    ring = list(region.polygon.exterior.coords)[:-1]
    return FencePolygon(tuple((lat, lon) for lon, lat, *_ in ring), inclusion)


# --- writing ----------------------------------------------------------------------------

def write_plan(path: Path | str, plan_or_items: PlanFile | Sequence[MissionItem], *,
               fence: Iterable[FenceShape] = (), rally: Iterable[RallyPoint] = (),
               home_lat_lon_alt: tuple[float, float, float] | None = None) -> None:
    """Write a .plan: a PlanFile, or a mission's items with the fence and rally points
    given beside them. Nothing is written unless the whole plan is valid."""
    if isinstance(plan_or_items, PlanFile):
        if tuple(fence) or tuple(rally) or home_lat_lon_alt is not None:
            raise TypeError("give fence/rally/home inside the PlanFile, or pass items")
        plan = plan_or_items
    elif hasattr(plan_or_items, "plan_files"):
        raise TypeError("a FormationPlan holds a mission per boat: write "
                        "plan.plan_files()[system_id], one file each")
    else:
        plan = PlanFile(tuple(plan_or_items), tuple(fence), tuple(rally), home_lat_lon_alt)
    try:
        text = json.dumps(plan_to_json(plan), indent=4, allow_nan=False) + "\n"
    except ValueError as exc:
        raise PlanFileError(f"{path}: {exc}") from None
    write_text(Path(path), text, PlanFileError)


def plan_to_json(plan: PlanFile) -> dict[str, Any]:
    """The .plan document (a dict ready for json.dumps). ValueError names a bad value."""
    items = []
    for k, it in enumerate(plan.mission):
        if not isinstance(it, MissionItem):
            raise ValueError(f"mission.items[{k}]: a MissionItem, not {type(it).__name__}")
        if it.mission_type != MissionType.MISSION:
            raise ValueError(f"mission.items[{k}]: a {MissionType(it.mission_type).name} "
                             "item in the mission (put fences in fence=, rally points in rally=)")
        params = [*(it.param1, it.param2, it.param3, it.param4),
                  to_file_xy(it.x, it.frame), to_file_xy(it.y, it.frame), it.z]
        for p, v in enumerate(params):
            if isinstance(v, float) and math.isinf(v):
                raise ValueError(f"mission.items[{k}].params[{p}]: {v} has no place in a plan")
        items.append({
            "type": "SimpleItem", "command": it.command, "frame": it.frame,
            "autoContinue": bool(it.autocontinue), "doJumpId": k + 1,
            "params": [None if isinstance(v, float) and math.isnan(v) else v for v in params],
        })
    home = plan.home_lat_lon_alt or _home_of(plan.mission)
    cruise = next((it.param2 for it in plan.mission
                   if it.command == M.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0), 1.0)
    polygons, circles = [], []
    for k, shape in enumerate(plan.fence):
        if isinstance(shape, FencePolygon):
            if len(shape.vertices_lat_lon_deg) < 3:
                raise ValueError(f"geoFence.polygons[{k}]: a polygon needs 3 vertices")
            polygons.append({"version": FENCE_SHAPE_VERSION, "inclusion": shape.inclusion,
                             "polygon": [[_finite(lat, "latitude"), _finite(lon, "longitude")]
                                         for lat, lon in shape.vertices_lat_lon_deg]})
        elif isinstance(shape, FenceCircle):
            if not shape.radius_m > 0:
                raise ValueError(f"geoFence.circles[{k}]: radius {shape.radius_m} must be > 0")
            circles.append({"version": FENCE_SHAPE_VERSION, "inclusion": shape.inclusion,
                            "circle": {"center": [_finite(shape.centre_lat_deg, "latitude"),
                                                  _finite(shape.centre_lon_deg, "longitude")],
                                       "radius": _finite(shape.radius_m, "radius")}})
        else:
            raise ValueError(f"fence[{k}]: a FencePolygon or FenceCircle, not "
                             f"{type(shape).__name__}")
    return {
        "fileType": "Plan", "version": FILE_VERSION, "groundStation": "Corral",
        "mission": {"version": SECTION_VERSION, "firmwareType": M.MAV_AUTOPILOT_GENERIC,
                    "vehicleType": M.MAV_TYPE_SURFACE_BOAT, "cruiseSpeed": cruise,
                    "hoverSpeed": cruise, "plannedHomePosition": list(home), "items": items},
        "geoFence": {"version": SECTION_VERSION, "polygons": polygons, "circles": circles},
        "rallyPoints": {"version": SECTION_VERSION,
                        "points": [[_finite(p.lat_deg, "latitude"), _finite(p.lon_deg, "longitude"),
                                    _finite(p.alt_m, "altitude")] for p in plan.rally]},
    }


def _home_of(mission: Sequence[MissionItem]) -> tuple[float, float, float]:
    for it in mission:
        if it.command in POSITIONED_COMMANDS and (it.x or it.y):
            return it.x / 1e7, it.y / 1e7, 0.0
    return 0.0, 0.0, 0.0


def _finite(v: float, what: str) -> float:
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
        raise ValueError(f"{what} {v!r} must be a finite number")
    return float(v)


# --- reading ----------------------------------------------------------------------------

_BARE_CONSTANT = re.compile(r"-?\b(NaN|Infinity)\b")


def read_plan(path: Path | str) -> PlanFile:
    """Read a .plan; PlanFileError names the file and the line or field that is wrong."""
    text = read_text(Path(path), PlanFileError)
    return plan_from_json_text(text, str(path))


def plan_from_json_text(text: str, source: str = "<plan>") -> PlanFile:
    def no_constants(token: str) -> None:
        raise ValueError(token)

    try:
        doc = json.loads(text, parse_constant=no_constants)
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{source}: line {exc.lineno} column {exc.colno}: "
                            f"not JSON: {exc.msg}") from None
    except ValueError as exc:
        m = _BARE_CONSTANT.search(text)
        line = text[:m.start()].count("\n") + 1 if m else 0
        raise PlanFileError(f"{source}: line {line}: {exc} is not JSON (QGroundControl "
                            "writes null for an unset param)") from None
    try:
        return plan_from_json(doc)
    except _FieldError as exc:
        raise PlanFileError(f"{source}: {exc.where}: {exc.what}") from None


class _FieldError(Exception):
    def __init__(self, where: str, what: str) -> None:
        super().__init__(f"{where}: {what}")
        self.where, self.what = where, what


def plan_from_json(doc: object) -> PlanFile:
    """A parsed .plan document to a PlanFile (raises _FieldError with the field path)."""
    top = _object(doc, "(top level)")
    if top.get("fileType") != "Plan":
        raise _FieldError("fileType", f"{top.get('fileType')!r}, a .plan says \"Plan\"")
    _version(top, "version", FILE_VERSION, "")
    mission = _object(top.get("mission"), "mission")
    _version(mission, "version", SECTION_VERSION, "mission.")
    items_json = mission.get("items")
    if not isinstance(items_json, list):
        raise _FieldError("mission.items", "must be a list of mission items")
    items = tuple(_item(j, k) for k, j in enumerate(items_json))
    home = None
    if "plannedHomePosition" in mission:
        h = mission["plannedHomePosition"]
        if not isinstance(h, list) or len(h) != 3:
            raise _FieldError("mission.plannedHomePosition", "must be [lat, lon, alt]")
        home = (_number(h[0], "mission.plannedHomePosition[0]", lo=-90, hi=90),
                _number(h[1], "mission.plannedHomePosition[1]", lo=-180, hi=180),
                _number(h[2], "mission.plannedHomePosition[2]"))
    fence: list[FenceShape] = []
    if "geoFence" in top:
        gf = _object(top["geoFence"], "geoFence")
        _version(gf, "version", SECTION_VERSION, "geoFence.")
        for k, p in enumerate(_list(gf.get("polygons", []), "geoFence.polygons")):
            where = f"geoFence.polygons[{k}]"
            p = _object(p, where)
            verts = _list(p.get("polygon"), f"{where}.polygon")
            if len(verts) < 3:
                raise _FieldError(f"{where}.polygon", f"{len(verts)} vertices, a polygon has 3+")
            fence.append(FencePolygon(tuple(_lat_lon(v, f"{where}.polygon[{i}]")
                                            for i, v in enumerate(verts)),
                                      _bool(p.get("inclusion", True), f"{where}.inclusion")))
        for k, c in enumerate(_list(gf.get("circles", []), "geoFence.circles")):
            where = f"geoFence.circles[{k}]"
            c = _object(c, where)
            circle = _object(c.get("circle"), f"{where}.circle")
            lat, lon = _lat_lon(circle.get("center"), f"{where}.circle.center")
            radius = _number(circle.get("radius"), f"{where}.circle.radius", lo=0)
            if radius == 0:
                raise _FieldError(f"{where}.circle.radius", "must be more than 0 m")
            fence.append(FenceCircle(lat, lon, radius,
                                     _bool(c.get("inclusion", True), f"{where}.inclusion")))
    rally: list[RallyPoint] = []
    if "rallyPoints" in top:
        rp = _object(top["rallyPoints"], "rallyPoints")
        _version(rp, "version", SECTION_VERSION, "rallyPoints.")
        for k, p in enumerate(_list(rp.get("points", []), "rallyPoints.points")):
            where = f"rallyPoints.points[{k}]"
            if not isinstance(p, list) or len(p) != 3:
                raise _FieldError(where, "a rally point is [lat, lon, alt]")
            lat, lon = _lat_lon(p[:2], where)
            rally.append(RallyPoint(lat, lon, _number(p[2], f"{where}[2]")))
    return PlanFile(items, tuple(fence), tuple(rally), home)


def _item(j: object, k: int) -> MissionItem:
    where = f"mission.items[{k}]"
    j = _object(j, where)
    kind = j.get("type")
    if kind == "ComplexItem":
        raise _FieldError(f"{where}.type", f"a ComplexItem ({j.get('complexItemType')}) is "
                          "not read here: save the plan with simple items")
    if kind != "SimpleItem":
        raise _FieldError(f"{where}.type", f"{kind!r}, expected \"SimpleItem\"")
    command = _whole(j.get("command"), f"{where}.command", 0, 0xFFFF)
    frame = _whole(j.get("frame"), f"{where}.frame", 0, 0xFF)
    auto = _bool(j.get("autoContinue"), f"{where}.autoContinue")
    params = j.get("params")
    if not isinstance(params, list) or len(params) != 7:
        raise _FieldError(f"{where}.params", "must be a list of 7 numbers or nulls")
    p = [_number_or_nan(v, f"{where}.params[{i}]") for i, v in enumerate(params)]
    xy = []
    for i, is_x in ((4, True), (5, False)):
        v = 0.0 if math.isnan(p[i]) else p[i]  # null position: 0, as MAVSDK reads it
        try:
            xy.append(from_file_xy(v, frame, is_x, "latitude" if is_x else "longitude"))
        except ValueError as exc:
            raise _FieldError(f"{where}.params[{i}]", str(exc)) from None
    return item(k, frame, command, p[0], p[1], p[2], p[3], xy[0], xy[1], p[6],
                autocontinue=int(auto))


def _object(v: object, where: str) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise _FieldError(where, f"must be an object, not {_kind(v)}")
    return v


def _list(v: object, where: str) -> list:
    if not isinstance(v, list):
        raise _FieldError(where, f"must be a list, not {_kind(v)}")
    return v


def _version(obj: Mapping[str, Any], key: str, wanted: int, prefix: str) -> None:
    v = obj.get(key)
    if v != wanted or isinstance(v, bool):
        raise _FieldError(f"{prefix}{key}", f"{v!r}; this reader knows version {wanted}")


def _bool(v: object, where: str) -> bool:
    if not isinstance(v, bool):
        raise _FieldError(where, f"must be true or false, not {_kind(v)}")
    return v


def _whole(v: object, where: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi \
            or v != int(v):
        raise _FieldError(where, f"must be a whole number {lo}..{hi}, not {_short(v)}")
    return int(v)


def _number(v: object, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _FieldError(where, f"must be a number, not {_kind(v)}")
    try:
        f = float(v)
    except OverflowError:
        raise _FieldError(where, f"{_short(v)} is too large for a number") from None
    if not math.isfinite(f):
        raise _FieldError(where, f"{v} is not a finite number")
    if not lo <= f <= hi:
        raise _FieldError(where, f"{v} outside {lo:g}..{hi:g}")
    return f


def _short(v: object) -> str:
    text = repr(v)
    return text if len(text) <= 24 else text[:20] + "..."


def _number_or_nan(v: object, where: str) -> float:
    if v is None:
        return math.nan
    return _number(v, where)


def _lat_lon(v: object, where: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) < 2:
        raise _FieldError(where, "must be [latitude, longitude]")
    return (_number(v[0], f"{where}[0]", -90, 90), _number(v[1], f"{where}[1]", -180, 180))


def _kind(v: object) -> str:
    return "null" if v is None else type(v).__name__
