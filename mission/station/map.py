"""The station's map picture (PNG): boats with their headings, the planned stations and
docking order, the spill region, and, when someone knows them, booms and oil.

The station itself knows only what the boats report and what it planned; booms and oil
come from elsewhere (the simulator's ground truth in `corral demo`). Metres east and
north of a reference point, no tiles: it draws offline, like the paper's Fig. 2 window.

Layout, fixed so a pixel can be found by hand: a square figure of `SIZE_PX`, the map axes
filling the square `AXES_RECT` of it, the view a square in metres (`view`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from companion.geo import LocalFrame

SIZE_PX = 800
DPI = 100
AXES_RECT = (0.08, 0.08, 0.84, 0.84)  # left, bottom, width, height (figure fractions)
BOAT_LENGTH_M = 1.2  # drawn size; the paper's hulls are about a metre long
MIN_HALF_VIEW_M = 10.0

LatLon = tuple[float, float]


@dataclass
class MapScene:
    """What to draw, in lat/lon degrees (headings in degrees true)."""

    boats: list[dict] = field(default_factory=list)
    """Each: system_id, lat_deg, lon_deg, heading_deg (None: unknown), and optional label."""
    stations: dict[int, LatLon] = field(default_factory=dict)
    order: list[int] = field(default_factory=list)
    region: list[LatLon] = field(default_factory=list)
    booms: list[list[LatLon]] = field(default_factory=list)
    oil: list[LatLon] = field(default_factory=list)
    title: str = ""
    notes: list[str] = field(default_factory=list)


def boat_colour(system_id: int) -> tuple[float, float, float]:
    import matplotlib

    return matplotlib.colormaps["tab10"](system_id % 10)[:3]


def auto_view(frame: LocalFrame, scene: MapScene) -> tuple[float, float, float]:
    """(east, north, half-width) in metres: a square round everything there is to draw."""
    pts = [(b["lat_deg"], b["lon_deg"]) for b in scene.boats if b.get("lat_deg") is not None]
    pts += list(scene.stations.values()) + scene.region + [p for b in scene.booms for p in b]
    pts += scene.oil[:: max(1, len(scene.oil) // 200)]
    if not pts:
        return 0.0, 0.0, MIN_HALF_VIEW_M
    ne = [frame.to_ne_m(*p) for p in pts]
    n0, n1 = min(p[0] for p in ne), max(p[0] for p in ne)
    e0, e1 = min(p[1] for p in ne), max(p[1] for p in ne)
    half = max(MIN_HALF_VIEW_M, 0.5 * max(n1 - n0, e1 - e0) * 1.15 + 3.0)
    return 0.5 * (e0 + e1), 0.5 * (n0 + n1), half


def draw_map(path: Path, scene: MapScene, frame: LocalFrame,
             view: tuple[float, float, float] | None = None) -> Path:
    """Write the PNG; `view` = (east, north, half-width) in metres about `frame`'s origin
    (default: everything in the scene)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    e_c, n_c, half = view or auto_view(frame, scene)
    fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
    ax = fig.add_axes(AXES_RECT)
    ax.set_xlim(e_c - half, e_c + half)
    ax.set_ylim(n_c - half, n_c + half)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(True, color="0.9", lw=0.5)

    def ne(points: Sequence[LatLon]) -> list[tuple[float, float]]:
        return [(e, n) for n, e in (frame.to_ne_m(*p) for p in points)]

    if scene.region:
        ax.add_patch(Polygon(ne(scene.region), closed=True, fill=True, fc=(0.2, 0.2, 0.2, 0.08),
                             ec="0.3", ls="--", lw=1.0))
    if scene.oil:
        pts = ne(scene.oil)
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=3, c="#5a3d1e", alpha=0.6,
                   lw=0, zorder=7)  # above the hulls: oil caught against one stays seen
    for boom in scene.booms:
        pts = ne(boom)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], color="#f0a000", lw=3.0,
                solid_capstyle="round")
    if scene.order and all(s in scene.stations for s in scene.order):
        ring = ne([scene.stations[s] for s in scene.order])
        ax.plot([p[0] for p in ring], [p[1] for p in ring], color="0.55", lw=0.8, ls=":")
        gap = [ring[-1], ring[0]]  # the last to close (upstream when the current is known)
        ax.plot([p[0] for p in gap], [p[1] for p in gap], color="0.75", lw=0.8, ls=(0, (1, 4)))
    for k, sid in enumerate(scene.order or sorted(scene.stations)):
        if sid not in scene.stations:
            continue
        (e, n), = ne([scene.stations[sid]])
        ax.plot([e], [n], marker="x", ms=8, mew=1.5, color=boat_colour(sid))
        ax.annotate(f"{k}:{sid}", (e, n), xytext=(5, -12), textcoords="offset points",
                    fontsize=8, color="0.25")
    for b in scene.boats:
        if b.get("lat_deg") is None:
            continue
        (e, n), = ne([(b["lat_deg"], b["lon_deg"])])
        ax.add_patch(Polygon(_hull_outline(e, n, b.get("heading_deg")), closed=True,
                             fc=boat_colour(b["system_id"]), ec="black", lw=0.6, zorder=5))
        ax.annotate(b.get("label") or str(b["system_id"]), (e, n), xytext=(6, 6),
                    textcoords="offset points", fontsize=9, weight="bold", zorder=6)
    if scene.title:
        fig.text(0.5, 0.965, scene.title, ha="center", va="center", fontsize=11)
    for i, note in enumerate(scene.notes[:2]):
        fig.text(0.08, 0.03 - 0.02 * i, note, fontsize=8, color="0.3")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def _hull_outline(e: float, n: float, heading_deg: float | None) -> list[tuple[float, float]]:
    """A pointed hull (bow along the heading); a square when the heading is unknown."""
    L = BOAT_LENGTH_M
    if heading_deg is None:
        h = L / 2
        return [(e - h, n - h), (e + h, n - h), (e + h, n + h), (e - h, n + h)]
    psi = math.radians(heading_deg)
    fwd = (math.sin(psi), math.cos(psi))  # (east, north) of the bow
    side = (math.cos(psi), -math.sin(psi))  # starboard
    pts = [(L * 0.75, 0.0), (-L * 0.5, L * 0.4), (-L * 0.5, -L * 0.4)]
    return [(e + x * fwd[0] + y * side[0], n + x * fwd[1] + y * side[1]) for x, y in pts]
