"""The simulator's ground truth of a formation, read back from `corral sim --record DIR`
(with `--world`): the boats' true tracks (truth.jsonl) and the booms, the oil, the ring and
the share of oil inside it as the simulator measured them (formation.jsonl, written by
`sim.recorder` with `sim.containment`; docs/world-file.md).

For `corral demo` and its bench, which judge the chain by what really happened in the
simulated water, not by what the boats or the station believe.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

EN = tuple[float, float]


@dataclass
class FormationSample:
    """One formation.jsonl line with booms; oil and containment every few of them."""

    t_s: float
    booms: list[dict]
    """Each: giver, receiver (system ids), deployed_m, length_m, points_en_m."""
    oil_en_m: list[EN] | None = None
    ring_closed: bool | None = None
    contained_fraction: float | None = None


@dataclass
class Truth:
    origin_lat_lon_deg: tuple[float, float]
    tracks: dict[int, list[tuple[float, float, float, float]]] = field(default_factory=dict)
    """id -> [(t_s, north_m, east_m, heading_rad)], one a second."""
    formation: list[FormationSample] = field(default_factory=list)
    latches: list[dict] = field(default_factory=list)

    @property
    def has_formation(self) -> bool:
        return bool(self.formation)

    def last_with_oil(self) -> FormationSample | None:
        for s in reversed(self.formation):
            if s.oil_en_m is not None:
                return s
        return None

    def first_closed_s(self) -> float | None:
        """When the simulator first saw the ring closed (at its 5 s oil cadence)."""
        for s in self.formation:
            if s.ring_closed:
                return s.t_s
        return None

    def boats_at(self, t_s: float) -> dict[int, tuple[float, float, float]]:
        """Each boat's last pose at or before t_s: (north_m, east_m, heading_rad)."""
        out = {}
        for sid, rows in self.tracks.items():
            best = None
            for t, n, e, h in rows:
                if t > t_s:
                    break
                best = (n, e, h)
            if best is not None:
                out[sid] = best
        return out


def _lines(path: Path):  # type: ignore[no-untyped-def]
    if not path.exists():
        return
    with open(path) as f:
        for line in f:
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                return  # the last line of a recording cut short


def read(directory: Path, every_s: float = 1.0) -> Truth:
    """The recording; boat tracks thinned to one sample per `every_s` of simulated time."""
    meta = json.loads((directory / "meta.json").read_text())
    truth = Truth(tuple(meta["origin_lat_lon_deg"]))  # type: ignore[arg-type]
    next_t = -1.0
    for d in _lines(directory / "truth.jsonl"):
        if d["t"] < next_t:
            continue
        next_t = d["t"] + every_s
        for b in d["boats"]:
            truth.tracks.setdefault(b["id"], []).append(
                (d["t"], b["north_m"], b["east_m"], b["heading_rad"]))
    for d in _lines(directory / "formation.jsonl"):
        truth.latches += d.get("latches", [])
        if "booms" not in d:
            continue
        oil = d.get("oil_en_m")
        truth.formation.append(FormationSample(
            d["t"], d["booms"], None if oil is None else [tuple(p) for p in oil],
            d.get("ring_closed"), d.get("contained_fraction")))
    return truth


def default_origin() -> tuple[float, float]:
    """The simulated world's lat/lon origin (`WorldSpec`'s default)."""
    from sim.world import DEFAULT_ORIGIN

    return DEFAULT_ORIGIN
