"""The simulator's ground truth of a formation, read back from `corral sim --record DIR`:
boat tracks, boom polylines, oil particles, and how much oil the booms enclose.

For `corral demo` and the formation bench, which judge the chain by what really happened
in the simulated water, not by what the boats or the station believe.

The recording's formation fields are simboom's (CHAIN_CONTRACT.md, "The sim world of a
formation"); read here as each truth line's `booms` (a list of polylines, points as
[north_m, east_m] or {"north_m", "east_m"}) and `oil` (particles in the same forms). A
recording without them has no booms or oil to measure: `Truth.has_formation` says so.
The ring is the largest polygon the boom lines enclose (shapely's polygonize), or None
while the chain is open.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path


def _ne(p: object) -> tuple[float, float]:
    if isinstance(p, dict):
        return float(p["north_m"]), float(p["east_m"])
    return float(p[0]), float(p[1])  # type: ignore[index]


@dataclass
class TruthSample:
    t_s: float
    boats: dict[int, tuple[float, float, float]]
    """id -> (north_m, east_m, heading_rad)."""
    booms: list[list[tuple[float, float]]] | None = None
    oil: list[tuple[float, float]] | None = None


@dataclass
class Truth:
    origin_lat_lon_deg: tuple[float, float]
    samples: list[TruthSample] = field(default_factory=list)

    @property
    def has_formation(self) -> bool:
        return any(s.booms is not None or s.oil is not None for s in self.samples)

    def last_with_oil(self) -> TruthSample | None:
        for s in reversed(self.samples):
            if s.oil is not None:
                return s
        return None


def read(directory: Path, every_s: float = 1.0) -> Truth:
    """The recording, one sample per `every_s` of simulated time (the file has 10 Hz)."""
    meta = json.loads((directory / "meta.json").read_text())
    truth = Truth(tuple(meta["origin_lat_lon_deg"]))  # type: ignore[arg-type]
    next_t = -1.0
    path = directory / "truth.jsonl"
    if not path.exists():
        return truth
    with open(path) as f:
        for line in f:
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                break  # the last line of a recording cut short
            if d["t"] < next_t:
                continue
            next_t = d["t"] + every_s
            boats = {b["id"]: (b["north_m"], b["east_m"], b["heading_rad"]) for b in d["boats"]}
            booms = [[_ne(p) for p in line] for line in d["booms"]] if "booms" in d else None
            oil = [_ne(p) for p in d["oil"]] if "oil" in d else None
            truth.samples.append(TruthSample(d["t"], boats, booms, oil))
    return truth


def ring_polygon(booms: list[list[tuple[float, float]]]):  # type: ignore[no-untyped-def]
    """The largest area the booms enclose (shapely Polygon in (east, north)), or None."""
    from shapely.geometry import LineString
    from shapely.ops import polygonize, unary_union

    lines = [LineString([(e, n) for n, e in b]) for b in booms if len(b) >= 2]
    if not lines:
        return None
    polys = list(polygonize(unary_union(lines)))
    return max(polys, key=lambda p: p.area) if polys else None


def contained_fraction(sample: TruthSample) -> float | None:
    """Share of the oil particles inside the ring (None: no oil, or no closed ring)."""
    if not sample.oil or not sample.booms:
        return None if not sample.oil else 0.0
    ring = ring_polygon(sample.booms)
    if ring is None:
        return 0.0
    import numpy as np
    from shapely import contains_xy

    pts = np.array([(e, n) for n, e in sample.oil])
    return float(np.mean(contains_xy(ring, pts[:, 0], pts[:, 1])))


def default_origin() -> tuple[float, float]:
    """The simulated world's lat/lon origin (`WorldSpec`'s default)."""
    from sim.world import DEFAULT_ORIGIN

    return DEFAULT_ORIGIN
