"""Map pictures of what the station knows: the boats as reported, the plan if any, and
whatever ground truth a caller adds (booms and oil, in the demo)."""

from __future__ import annotations

from pathlib import Path

from companion.geo import LocalFrame
from mission.station.map import MapScene, draw_map
from mission.station.planning import StationPlan


def station_scene(station, plan: StationPlan | None, title: str = "") -> MapScene:  # type: ignore[no-untyped-def]
    boats = [{"system_id": b["system_id"], "lat_deg": b["lat_deg"], "lon_deg": b["lon_deg"],
              "heading_deg": b["heading_deg"]} for b in station.fleet.snapshot()]
    scene = MapScene(boats=boats, title=title)
    if plan is not None:
        scene.stations, scene.order, scene.region = plan.stations, plan.order, plan.region
    return scene


def reference_frame(scene: MapScene) -> LocalFrame:
    if scene.region:
        lat = sum(p[0] for p in scene.region) / len(scene.region)
        lon = sum(p[1] for p in scene.region) / len(scene.region)
        return LocalFrame(lat, lon)
    for b in scene.boats:
        if b["lat_deg"] is not None:
            return LocalFrame(b["lat_deg"], b["lon_deg"])
    return LocalFrame(0.0, 0.0)


def station_map(station, path: Path, plan: StationPlan | None = None, title: str = "",  # type: ignore[no-untyped-def]
                scene: MapScene | None = None) -> Path:
    scene = scene or station_scene(station, plan, title or f"t = {station.now_s():.0f} s")
    return draw_map(path, scene, reference_frame(scene))
