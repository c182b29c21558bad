"""The station's side of planning: calls the planner (`mission.planner`, imported only
when a plan is made, so the rest of the station works without it) and keeps a plan on
disk for `deploy`.

A plan directory holds:
  plan.json           the station's own record: formation id, boom length, chain order,
                      stations, the region's outline and every boat's mission item by item
                      (the exact values uploaded, NaN included)
  formation.geojson   the planner's `FormationPlan.to_geojson()`
  boat-<sysid>.plan   each boat's mission as a QGroundControl plan file (the planner's
                      `FormationPlan.plan_files()`, written by `mission.plan_file`)
  plan.png            the map picture of the plan
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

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


@dataclass(frozen=True)
class RegionSpec:
    """The spill region as the operator gave it: a circle, a GeoJSON document or an
    outline of (lat, lon) vertices; the planner's `mission.regions.Region` is made from it
    only when a plan is made."""

    name: str
    circle: tuple[float, float, float] | None = None  # lat, lon, radius_m
    geojson: dict | None = None
    outline: tuple[tuple[float, float], ...] = ()

    def region(self) -> object:
        try:
            from mission.regions import Region
        except ImportError as e:
            raise PlanningUnavailable(f"no planner in this build ({e})") from e
        if self.circle is not None:
            return Region.from_circle(*self.circle, name=self.name)
        if self.geojson is not None:
            return Region.from_geojson(self.geojson, name=self.name)
        return Region.from_polygon(list(self.outline), name=self.name)

    def outline_lat_lon(self) -> list[tuple[float, float]]:
        """The outline to draw, without the planner."""
        if self.circle is not None:
            return circle_outline(*self.circle)
        if self.geojson is not None:
            return geojson_outline(self.geojson, self.name)
        return list(self.outline)


def plan_formation(spec: RegionSpec, boats: list[tuple[int, float, float]],
                   boom_length_m: float, boom_count: int, formation_id: int = 1,
                   current_toward_rad: float | None = None) -> tuple[StationPlan, object]:
    """The planner's plan for these boats (system id, lat, lon) round the region; the
    station's record of it and the planner's own FormationPlan. Raises PlanningUnavailable
    without the planner, and the planner's PlanError / RegionError (ValueErrors, with
    messages that say what is wrong) on a plan that cannot be made."""
    try:
        from mission import planner
    except ImportError as e:
        raise PlanningUnavailable(f"no planner in this build ({e})") from e
    region = spec.region()
    starts = [planner.BoatStart(s, lat, lon) for s, lat, lon in boats]
    fp = planner.plan_formation(region, starts, boom_length_m, boom_count,
                                formation_id=formation_id,
                                current_toward_rad=current_toward_rad)
    plan = StationPlan(fp.formation_id, fp.boom_length_m, list(fp.order),
                       {int(s): (float(p[0]), float(p[1])) for s, p in fp.stations.items()},
                       {int(s): list(items) for s, items in fp.missions.items()},
                       [(lat, lon) for lon, lat, *_ in region.polygon.exterior.coords])
    return plan, fp


def circle_outline(lat_deg: float, lon_deg: float, radius_m: float, points: int = 72
                   ) -> list[tuple[float, float]]:
    """A circle as a polygon in (lat, lon), counter-clockwise from east."""
    from companion.geo import LocalFrame

    f = LocalFrame(lat_deg, lon_deg)
    return [f.to_lat_lon(radius_m * math.sin(2 * math.pi * k / points),
                         radius_m * math.cos(2 * math.pi * k / points)) for k in range(points)]


def read_geojson(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: {e}") from e
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: not a GeoJSON object")
    return doc


def geojson_outline(doc: dict, where: str) -> list[tuple[float, float]]:
    """The first Polygon's outer ring (or a Point with `radius_m`, as a circle) of a
    GeoJSON document, as (lat, lon), for drawing. Errors name the field."""
    geom, props = doc, {}
    if doc.get("type") == "FeatureCollection":
        feats = doc.get("features") or []
        if not feats:
            raise ValueError(f"{where}: features: empty")
        doc = feats[0]
    if doc.get("type") == "Feature":
        geom, props = doc.get("geometry") or {}, doc.get("properties") or {}
    try:
        if geom.get("type") == "Point" and "radius_m" in props:
            lon, lat = geom["coordinates"][:2]
            return circle_outline(float(lat), float(lon), float(props["radius_m"]))
        if geom.get("type") != "Polygon":
            raise ValueError(f"{where}: geometry.type: {geom.get('type')!r}, want 'Polygon'")
        return [(float(p[1]), float(p[0])) for p in geom["coordinates"][0]]
    except (KeyError, IndexError, TypeError) as e:
        raise ValueError(f"{where}: geometry.coordinates: {e}") from e


def write_plan_dir(directory: Path, plan: StationPlan, formation: object | None = None) -> None:
    """plan.json always; the GeoJSON and the .plan files when the planner made the plan."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "plan.json").write_text(json.dumps(plan.to_json(), indent=1) + "\n")
    if formation is None:
        return
    (directory / "formation.geojson").write_text(
        json.dumps(formation.to_geojson(), indent=1) + "\n")  # type: ignore[attr-defined]
    from mission.plan_file import write_plan

    for sid, plan_file in formation.plan_files().items():  # type: ignore[attr-defined]
        write_plan(directory / f"boat-{sid}.plan", plan_file)


def read_plan_dir(directory: Path) -> StationPlan:
    path = directory / "plan.json" if directory.is_dir() else directory
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: {e}") from e
    return StationPlan.from_json(doc, str(path))

