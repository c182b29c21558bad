"""The station's side of planning: calls the planner (`mission.planner`, imported only
when a plan is made, so the rest of the station works without it) and keeps a plan on
disk for `deploy`.

A plan directory holds:
  plan.json           the station's own record: formation id, boom length, chain order,
                      stations, the region's outline and every boat's mission item by item
                      (the exact values uploaded, NaN included)
  formation.geojson   the planner's `FormationPlan.to_geojson()`
  boat-<sysid>.plan   each boat's mission as a QGroundControl plan file
  plan.png            the map picture of the plan
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from mission.items import MissionItem


class PlanningUnavailable(RuntimeError):
    """The planner is not in this build."""


@dataclass
class StationPlan:
    """What `deploy` needs of a formation plan, whoever made it."""

    formation_id: int
    boom_length_m: float
    order: list[int]
    stations: dict[int, tuple[float, float]]
    missions: dict[int, list[MissionItem]]
    region: list[tuple[float, float]]
    """The region's outline, (lat, lon) degrees."""

    def to_json(self) -> dict:
        return {"formation_id": self.formation_id, "boom_length_m": self.boom_length_m,
                "order": self.order,
                "stations": {str(s): list(p) for s, p in self.stations.items()},
                "region": [list(p) for p in self.region],
                "missions": {str(s): [i.to_dict() for i in items]
                             for s, items in self.missions.items()}}

    @classmethod
    def from_json(cls, d: dict, where: str = "plan") -> StationPlan:
        try:
            return cls(int(d["formation_id"]), float(d["boom_length_m"]),
                       [int(s) for s in d["order"]],
                       {int(s): (float(p[0]), float(p[1])) for s, p in d["stations"].items()},
                       {int(s): [MissionItem.from_dict(i) for i in items]
                        for s, items in d["missions"].items()},
                       [(float(p[0]), float(p[1])) for p in d.get("region", [])])
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise ValueError(f"{where}: not a station plan ({type(e).__name__}: {e})") from e


def plan_formation(region_outline: list[tuple[float, float]], region_name: str,
                   boats: list[tuple[int, float, float]], boom_length_m: float,
                   boom_count: int, formation_id: int = 1,
                   current_toward_rad: float | None = None) -> tuple[StationPlan, object]:
    """The planner's plan for these boats (system id, lat, lon) round the region; the
    station's record of it and the planner's own FormationPlan. Raises PlanningUnavailable
    without the planner, and the planner's PlanError on a plan that cannot be made."""
    try:
        from mission import planner, regions
    except ImportError as e:
        raise PlanningUnavailable(f"no planner in this build ({e})") from e
    region = _region(regions, region_outline, region_name)
    starts = [planner.BoatStart(s, lat, lon) for s, lat, lon in boats]
    fp = planner.plan_formation(region, starts, boom_length_m, boom_count,
                                formation_id=formation_id,
                                current_toward_rad=current_toward_rad)
    plan = StationPlan(fp.formation_id, fp.boom_length_m, list(fp.order),
                       {int(s): (float(p[0]), float(p[1])) for s, p in fp.stations.items()},
                       {int(s): list(items) for s, items in fp.missions.items()},
                       list(region_outline))
    return plan, fp


def _region(regions: object, outline: list[tuple[float, float]], name: str) -> object:
    """A `mission.regions.Region` from an outline in (lat, lon). The contract names the
    class, not its constructors: a `from_polygon`/`from_latlon` factory if it has one,
    else Region(shapely polygon in GeoJSON's (lon, lat) order, name)."""
    cls = regions.Region  # type: ignore[attr-defined]
    for factory in ("from_polygon", "from_latlon"):
        f = getattr(cls, factory, None)
        if f is not None:
            return f(outline, name=name)
    from shapely.geometry import Polygon

    return cls(Polygon([(lon, lat) for lat, lon in outline]), name)


def circle_outline(lat_deg: float, lon_deg: float, radius_m: float, points: int = 72
                   ) -> list[tuple[float, float]]:
    """A circle as a polygon in (lat, lon), counter-clockwise from east."""
    from companion.geo import LocalFrame

    f = LocalFrame(lat_deg, lon_deg)
    return [f.to_lat_lon(radius_m * math.sin(2 * math.pi * k / points),
                         radius_m * math.cos(2 * math.pi * k / points)) for k in range(points)]


def read_geojson_outline(path: Path) -> list[tuple[float, float]]:
    """The first Polygon's outer ring of a GeoJSON file (Feature, FeatureCollection or a
    bare geometry), as (lat, lon). Errors name the file and the field."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: {e}") from e
    geom = doc
    if doc.get("type") == "FeatureCollection":
        feats = doc.get("features") or []
        if not feats:
            raise ValueError(f"{path}: features: empty")
        geom = feats[0].get("geometry", {})
    elif doc.get("type") == "Feature":
        geom = doc.get("geometry", {})
    if geom.get("type") != "Polygon":
        raise ValueError(f"{path}: geometry.type: {geom.get('type')!r}, want 'Polygon'")
    try:
        ring = geom["coordinates"][0]
        return [(float(p[1]), float(p[0])) for p in ring]
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: geometry.coordinates: {e}") from e


def write_plan_dir(directory: Path, plan: StationPlan, formation: object | None = None) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "plan.json").write_text(json.dumps(plan.to_json(), indent=1) + "\n")
    if formation is not None and hasattr(formation, "to_geojson"):
        gj = formation.to_geojson()
        (directory / "formation.geojson").write_text(
            gj if isinstance(gj, str) else json.dumps(gj, indent=1) + "\n")
    for sid, items in plan.missions.items():
        (directory / f"boat-{sid}.plan").write_text(
            json.dumps(qgc_plan(items, plan.stations.get(sid)), indent=1) + "\n")


def read_plan_dir(directory: Path) -> StationPlan:
    path = directory / "plan.json" if directory.is_dir() else directory
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: {e}") from e
    return StationPlan.from_json(doc, str(path))


def qgc_plan(items: list[MissionItem], home: tuple[float, float] | None) -> dict:
    """A QGroundControl .plan document (mission only; empty fence and rally)."""
    def num(v: float) -> float | None:
        return None if math.isnan(v) else v

    out = []
    for i, it in enumerate(items):
        out.append({"type": "SimpleItem", "autoContinue": bool(it.autocontinue),
                    "command": it.command, "doJumpId": i + 1, "frame": it.frame,
                    "params": [num(it.param1), num(it.param2), num(it.param3),
                               num(it.param4), it.x / 1e7, it.y / 1e7, num(it.z)],
                    "Altitude": num(it.z), "AltitudeMode": 1, "AMSLAltAboveTerrain": None})
    lat, lon = home if home is not None else (items[0].x / 1e7 if items else 0.0,
                                              items[0].y / 1e7 if items else 0.0)
    return {"fileType": "Plan", "groundStation": "Corral", "version": 1,
            "mission": {"version": 2, "firmwareType": M.MAV_AUTOPILOT_GENERIC,
                        "vehicleType": M.MAV_TYPE_SURFACE_BOAT, "cruiseSpeed": 1.0,
                        "hoverSpeed": 1.0, "plannedHomePosition": [lat, lon, 0],
                        "items": out},
            "geoFence": {"version": 2, "circles": [], "polygons": []},
            "rallyPoints": {"version": 2, "points": []}}
