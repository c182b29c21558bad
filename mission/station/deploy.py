"""A formation's deployment, step by step as the paper's operator runs it (section 3):
find the boats, upload each its mission (and download it back to check), arm them, put
them in AUTO, wait until every boat keeps station on its way-point, start the chain, and
follow it to the closed ring or to a safe stop.

Each step says what it did on the station's timeline and the deployment stops at the first
step that did not work for every boat, with the reason in `Deployment.failure`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from autopilot_bridge.dialect import mavlink as M
from mission.station.fleet import CHAIN_WAITING_START
from mission.station.planning import StationPlan
from mission.station.station import Station

DISCOVER_TIMEOUT_S = 60.0
ON_STATION_TIMEOUT_S = 600.0


@dataclass
class Deployment:
    plan: StationPlan
    steps: list[str] = field(default_factory=list)
    failure: str | None = None
    identical: bool = False
    started: bool = False
    on_station_s: float | None = None
    start_s: float | None = None

    def fail(self, station: Station, why: str) -> Deployment:
        self.failure = why
        station.say(f"deploy stopped: {why}", M.MAV_SEVERITY_ERROR)
        return self


def deploy(station: Station, plan: StationPlan, start: bool = True,
           discover_timeout_s: float = DISCOVER_TIMEOUT_S,
           on_station_timeout_s: float = ON_STATION_TIMEOUT_S) -> Deployment:
    d = Deployment(plan)
    sids = sorted(plan.missions)
    found = station.discover(len(sids), discover_timeout_s)
    missing = sorted(set(sids) - set(found))
    if missing:
        return d.fail(station, f"boat(s) {missing} not found ready to arm")
    d.steps.append("discovered")
    ups = station.upload(plan.missions)
    bad = {s: u.error or "timed out" for s, u in ups.items() if not u.ok}
    if bad:
        return d.fail(station, f"upload failed: {bad}")
    d.steps.append("uploaded")
    diffs = station.verify(plan.missions)
    if any(diffs.values()):
        return d.fail(station, f"missions differ after download: "
                               f"{ {s: v[0] for s, v in diffs.items() if v} }")
    d.identical = True
    d.steps.append("verified")
    station.watch_formation(plan.order, plan.missions)
    if not _all_accepted(station.arm(sids)):
        return d.fail(station, "not every boat armed")
    d.steps.append("armed")
    if not _all_accepted(station.start_missions(sids)):
        return d.fail(station, "not every boat took AUTO")
    d.steps.append("auto")
    if not start:
        return d
    waits = {s: station.formation.wait_seq(s) for s in sids}  # type: ignore[union-attr]

    def on_station() -> bool:
        for s in sids:
            b = station.fleet.boats[s]
            if b.chain is not None and b.chain.state == CHAIN_WAITING_START:
                continue
            if waits[s] is None or b.mission_seq != waits[s]:
                return False
        return True

    station.say("waiting for every boat to keep station on its way-point")
    if not station.run_until(on_station, on_station_timeout_s):
        late = [s for s in sids if station.fleet.boats[s].mission_seq != waits[s]]
        return d.fail(station, f"boat(s) {late} not on station after {on_station_timeout_s:.0f} s")
    d.on_station_s = station.now_s()
    d.steps.append("on station")
    station.say("every boat on station: CHAIN FORMATION START")
    took = station.start_formation(sids, plan.formation_id)
    d.start_s = station.now_s()
    if not all(took.values()):
        refused = [s for s, ok in took.items() if not ok]
        station.stop_safely(f"boat(s) {refused} did not take the formation start")
        return d.fail(station, f"boat(s) {refused} did not take the formation start")
    d.started = True
    d.steps.append("started")
    return d


def follow(station: Station, timeout_s: float) -> bool:
    """Pump until the ring closes, a boat fails (the station then stops them), or the time
    is up; whether the ring closed."""
    f = station.formation
    assert f is not None
    station.run_until(lambda: f.ring_closed_s is not None or f.failure is not None, timeout_s)
    return f.ring_closed_s is not None


def _all_accepted(results: dict[int, int | None]) -> bool:
    return all(r == M.MAV_RESULT_ACCEPTED for r in results.values())
