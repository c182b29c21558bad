"""`corral demo`: N simulated boats in a river form a boom ring round a drifting spill,
deployed by the monitoring station over MAVLink, and a report of what happened.

One command, headless. It starts `corral sim` as its own process (N boats, `river`, the
companion's vision on, the formation's world file when the simulator takes one), talks to
it only through the station (`mission.station`: MAVLink on a loopback port), plans the
ring with the planner, deploys it (upload, download-back check, arm, AUTO, chain start),
follows it to the closed ring, keeps it closed a while, and prints a summary: time to
enclose, dockings tried and succeeded, oil contained by the simulator's ground truth.

The report folder has the map snapshots (maps/*.png), the boats' tracks
(trajectories.png), each docking's range over time (docking.png), the timeline
(events.log), the summary (summary.txt, summary.json), the plan, and the tlog.

Parts of the chain arrive on separate branches (the planner, the executor of the chain
steps, the simulator's booms and oil); without one the demo still runs as far as it can
and the summary says what did not happen and why.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import free_loopback_port
from companion.arguments import finite_float, int_in
from companion.clock import WallClock
from companion.geo import LocalFrame
from mission.station import planning
from mission.station.deploy import deploy
from mission.station.fleet import chain_status_decoded
from mission.station.link import FleetLink
from mission.station.map import MapScene, draw_map
from mission.station.station import Station
from mission.station.view import event_line

BOOM_LENGTH_M = 10.0
SPILL_NORTH_M = 30.0  # the spill's centre, north of the boats' start line
OIL_PARTICLES = 400
MIN_SPILL_RADIUS_M = 0.6  # above the planner's least region (1 m²); two boats ring no more
START_RING_MARGIN_M = 12.0  # the boats start this far outside the spill's edge
# The operator's estimate of the oil's drift in `river` (its 0.3 m/s current toward east
# and 4 m/s of wind from 20 degrees on the slick), as measured in the simulator's ground
# truth: 0.23 m/s toward 97 degrees. The ring goes where the oil will be in LEAD_S.
DRIFT_TOWARD_DEG = 97.0
DRIFT_M_S = 0.23
LEAD_S = 120.0


@dataclass
class Features:
    planner: bool
    world_file: bool
    chain_status: bool

    def missing(self) -> list[str]:
        out = []
        if not self.planner:
            out.append("no planner (mission.planner): the formation cannot be planned")
        if not self.world_file:
            out.append("`corral sim` takes no --world: no booms or oil in the water")
        if not self.chain_status:
            out.append("no CORRAL_CHAIN_STATUS in the dialect: the chain steps are not run "
                       "by the boats' executor")
        return out


def features(python: str) -> Features:
    help_text = subprocess.run([python, "-m", "companion.cli", "sim", "--help"],
                               capture_output=True, text=True, timeout=60).stdout
    return Features(importlib.util.find_spec("mission.planner") is not None,
                    "--world" in help_text, chain_status_decoded())


@dataclass
class Scenario:
    """The demo's water, in metres about the simulator's origin (north, east).

    The river carries the oil: the operator rings the water the spill will have drifted
    into by the time the chain closes (`region_centre_ne_m`, `lead_s` of the current she
    estimates downstream of the oil), so the ring's upstream gap, the last to close, opens
    towards the arriving oil and the booms already out downstream stop it."""

    boats: int
    region_centre_ne_m: tuple[float, float]
    spill_radius_m: float
    boom_length_m: float
    spill_centre_ne_m: tuple[float, float] = (0.0, 0.0)
    """Where the oil is at the start."""
    starts_ne_m: list[tuple[float, float]] = field(default_factory=list)


def spill_radius_m(boats: int, boom_length_m: float) -> float:
    """A spill the planner can ring with these booms, with room to spare: 80 % of the
    largest circle it can (`planner.largest_circle_radius_m`); without the planner, the
    chord bound: N chords of at most fill x L round a circle kept `clearance` off the
    spill, so (r + clearance) <= (fill L / 2) cot(pi / N)."""
    if importlib.util.find_spec("mission.planner") is not None:
        from mission import planner

        if hasattr(planner, "largest_circle_radius_m"):
            r = planner.largest_circle_radius_m(boats, boom_length_m)
        else:
            r = 0.5 * planner.BOOM_FILL * boom_length_m / math.tan(math.pi / boats) \
                - planner.CLEARANCE_M
    else:  # chain-contract.md's BOOM_FILL, a 3 m clearance
        r = 0.4 * boom_length_m / math.tan(math.pi / boats) - 3.0
    return max(MIN_SPILL_RADIUS_M, 0.8 * r)


def scenario(boats: int, boom_length_m: float, world_file: bool, drift_m_s: float = 0.0,
             drift_toward_deg: float | None = None, lead_s: float = 0.0) -> Scenario:
    """`drift_*`: how the oil drifts (the current and the wind on it), as the operator
    estimates it; the ring goes `lead_s` of that drift downstream of the oil."""
    r = spill_radius_m(boats, boom_length_m)
    centre = (SPILL_NORTH_M + r, 0.5 * (boats - 1) * 6.0)
    sc = Scenario(boats, centre, r, boom_length_m, centre)
    if drift_toward_deg is not None and drift_m_s > 0:
        d = drift_m_s * lead_s
        t = math.radians(drift_toward_deg)
        sc.spill_centre_ne_m = (centre[0] - d * math.cos(t), centre[1] - d * math.sin(t))
    if world_file:  # start round the ring, outside it, as boats arriving from everywhere
        n0, e0 = sc.region_centre_ne_m
        R = r + START_RING_MARGIN_M
        sc.starts_ne_m = [(n0 + R * math.cos(2 * math.pi * k / boats + 0.3),
                           e0 + R * math.sin(2 * math.pi * k / boats + 0.3))
                          for k in range(boats)]
    else:  # `corral sim` lines them up abreast, 6 m apart, heading north
        sc.starts_ne_m = [(0.0, 6.0 * k) for k in range(boats)]
    return sc


def world_json(sc: Scenario, frame: LocalFrame, oil_at_close: bool = False) -> dict:
    """The formation's world file (`corral sim --world FILE`, docs/world-file.md): the
    boats' starts, each facing the ring's centre, the spill as a circle of particles, one boom
    length for every reel."""
    lat, lon = frame.to_lat_lon(*sc.spill_centre_ne_m)
    n0, e0 = sc.region_centre_ne_m
    boats = []
    for n, e in sc.starts_ne_m:
        b_lat, b_lon = frame.to_lat_lon(n, e)
        boats.append({"lat_deg": b_lat, "lon_deg": b_lon,
                      "heading_deg": math.degrees(math.atan2(e0 - e, n0 - n)) % 360.0})
    return {"origin": {"lat_deg": frame.origin_lat_deg, "lon_deg": frame.origin_lon_deg},
            "boom_length_m": sc.boom_length_m, "boats": boats,
            "spill": {"circle": {"lat_deg": lat, "lon_deg": lon, "radius_m": sc.spill_radius_m},
                      "particles": OIL_PARTICLES,
                      "release": "ring_closed" if oil_at_close else "start"}}


def camera_args(vision: bool) -> list[str]:
    """`corral sim`'s camera flags: with vision, cameras only on the boats that dock;
    without, none, and the recording keeps only its ground truth (every boat's frames at
    10 Hz cost more than the rest of an 8-boat sim and filled 11 GB in 7 minutes)."""
    return ["--vision", "--vision-on-demand"] if vision else ["--no-frames"]


@dataclass
class DemoResult:
    features: Features
    boats_found: int = 0
    planned: bool = False
    identical: bool = False
    started: bool = False
    ring_closed: bool = False
    time_to_enclose_s: float | None = None
    """Simulated seconds from the chain's start to the ring's close (the boats' clock)."""
    ring_closed_boot_s: float | None = None
    """When the ring closed, on the boats' clock (simulated time in SITL)."""
    dockings: dict[str, int] = field(default_factory=lambda: {"tried": 0, "succeeded": 0})
    oil_contained: float | None = None
    failure: str | None = None
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def to_json(self) -> dict:
        return {"boats_found": self.boats_found, "planned": self.planned,
                "missions_identical": self.identical, "started": self.started,
                "ring_closed": self.ring_closed, "ring_closed_boot_s": self.ring_closed_boot_s,
                "time_to_enclose_s": self.time_to_enclose_s,
                "dockings": self.dockings, "oil_contained": self.oil_contained,
                "failure": self.failure, "not_available": self.features.missing(),
                "notes": self.notes, "wall_s": round(self.wall_s, 1)}

    def summary(self) -> str:
        lines = [f"boats found: {self.boats_found}",
                 f"missions planned: {'yes' if self.planned else 'NO'}; "
                 f"downloaded back identical: {'yes' if self.identical else 'NO'}",
                 f"chain formation started: {'yes' if self.started else 'NO'}",
                 "ring: " + (f"CLOSED, {self.time_to_enclose_s:.0f} s after the start"
                             if self.ring_closed and self.time_to_enclose_s is not None
                             else "CLOSED" if self.ring_closed else "not closed"),
                 f"dockings: {self.dockings['succeeded']} succeeded of "
                 f"{self.dockings['tried']} tried",
                 "oil contained: " + ("not measured" if self.oil_contained is None
                                      else f"{100 * self.oil_contained:.1f} %")]
        if self.failure:
            lines.append(f"stopped: {self.failure}")
        for m in self.features.missing():
            lines.append(f"not in this build: {m}")
        lines += self.notes
        lines.append(f"wall time: {self.wall_s:.0f} s")
        return "\n".join(lines)


class Tracks:
    """The boats' reported positions over time, for the report's plots."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, int, float, float, float | None]] = []
        self._next_s = 0.0

    def sample(self, station: Station, every_s: float = 1.0) -> None:
        now = station.now_s()
        if now < self._next_s:
            return
        self._next_s = now + every_s
        for b in station.fleet.boats.values():
            if b.lat_deg is not None:
                self.rows.append((b.boot_s if b.boot_s is not None else now, b.system_id,
                                  b.lat_deg, b.lon_deg, b.heading_deg))


def run(out: Path, boats: int = 6, seed: int = 7, speedup: float = 0.0,
        scenario_name: str = "river", vision: bool = True, boom_length_m: float = BOOM_LENGTH_M,
        current_toward_deg: float | None = 90.0, drift_toward_deg: float = DRIFT_TOWARD_DEG,
        drift_m_s: float = DRIFT_M_S, lead_s: float = LEAD_S, form_timeout_s: float = 600.0,
        after_close_s: float = 60.0, snapshot_every_s: float = 30.0,
        quiet: bool = False, oil_at_close: bool = False, web: bool = False,
        gps: str = "rtk") -> DemoResult:
    """The whole demo into the folder `out`; times in wall seconds except where named."""
    clock = WallClock()
    python = sys.executable
    feats = features(python)
    result = DemoResult(feats)
    out.mkdir(parents=True, exist_ok=True)
    (out / "maps").mkdir(exist_ok=True)
    (out / "tlogs").mkdir(exist_ok=True)
    if oil_at_close:  # the oil goes in where the ring is planned: nothing to lead
        lead_s = 0.0
    sc = scenario(boats, boom_length_m, feats.world_file, drift_m_s, drift_toward_deg, lead_s)
    origin = _sim_origin()
    frame = LocalFrame(*origin)
    port = free_loopback_port()
    cmd = [python, "-m", "companion.cli", "sim", "--boats", str(boats), "--scenario",
           scenario_name, "--gcs", f"udpout:127.0.0.1:{port}", "--speedup", str(speedup),
           "--seed", str(seed), "--state-dir", str(out / "state"),
           "--tlog", str(out / "tlogs" / "sim.tlog"), "--gps-outages-per-h", "0"]
    cmd += camera_args(vision)
    if gps != "standard":
        cmd += ["--gps", gps]
    record = out / "truth"
    if feats.world_file:
        world = world_json(sc, frame, oil_at_close)
        (out / "world.json").write_text(json.dumps(world, indent=1) + "\n")
        cmd += ["--world", str(out / "world.json"), "--record", str(record)]
    log_file = open(out / "sim.log", "wb")
    sim = subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT)
    events_log = open(out / "events.log", "w", buffering=1)  # line by line: tail -f it

    def on_event(ev) -> None:  # type: ignore[no-untyped-def]
        line = event_line(ev)
        events_log.write(line + "\n")
        if not quiet and (ev.kind in ("station", "chain", "lost", "discovered")
                          or ev.severity <= M.MAV_SEVERITY_WARNING):
            print(line, flush=True)

    station = Station(FleetLink(f"udpin:127.0.0.1:{port}"), on_event=on_event)
    page = None
    if web:  # the same scenario in the station's page, watching (it sends no commands)
        from mission.station.web.server import serve_in_background

        page = serve_in_background(station, reference=origin, frames_dir=out / "state",
                                   truth_dir=record if feats.world_file else None)
        print(f"corral demo: watch it at {page.url_with_token}", flush=True)
    tracks = Tracks()
    station.tickers.append(lambda: tracks.sample(station))
    plan = None
    snap = None
    try:
        found = station.discover(boats, 90.0)
        result.boats_found = len(found)
        if len(found) < boats:
            result.failure = f"only {len(found)} of {boats} boats came up"
            return result
        spill = planning.RegionSpec("spill", circle=(*frame.to_lat_lon(*sc.region_centre_ne_m),
                                                     sc.spill_radius_m))
        region = spill.outline_lat_lon()
        snap = _Snapshots(out / "maps", station, frame, region, snapshot_every_s)
        snap.take("start")
        if not feats.planner:
            result.notes.append("nothing was deployed: no planner to make the missions")
            return result
        starts = [(s, station.fleet.boats[s].lat_deg, station.fleet.boats[s].lon_deg)
                  for s in found]
        toward = None if current_toward_deg is None else math.radians(current_toward_deg)
        try:
            plan, fp = planning.plan_formation(spill, starts, boom_length_m, boats, 1, toward)
        except Exception as e:  # the planner's PlanError says why
            result.failure = f"plan: {e}"
            return result
        result.planned = True
        planning.write_plan_dir(out / "plan", plan, fp)
        snap.plan = plan
        if page is not None:
            page.bridge.show_plan(plan)
        d = deploy(station, plan, on_station_timeout_s=form_timeout_s)
        result.identical = d.identical
        result.started = d.started
        if d.failure:
            result.failure = d.failure
            return result
        f = station.formation
        assert f is not None
        start_boot = _boot_s(station)
        end = clock.now_s() + form_timeout_s
        while f.ring_closed_s is None and f.failure is None and clock.now_s() < end:
            station.pump(0.1)
            snap.maybe()
        result.dockings = station.dockings()
        if f.ring_closed_s is not None:
            result.ring_closed = True
            closed_boot = _boot_s(station)
            result.ring_closed_boot_s = closed_boot
            if start_boot is not None and closed_boot is not None:
                result.time_to_enclose_s = closed_boot - start_boot
            snap.take("ring-closed")
            target = (closed_boot or 0.0) + after_close_s
            station.run_until(lambda: (_boot_s(station) or 0.0) >= target,
                              after_close_s * 3 + 30.0)
        elif f.failure:
            result.failure = f.failure
        else:
            result.failure = f"ring not closed within {form_timeout_s:.0f} s"
            station.stop_safely(result.failure)
        result.dockings = station.dockings()
    finally:
        if snap is not None:
            station.run_until(lambda: False, 1.0)  # the boats' last word, for the picture
            snap.take("end")
        if page is not None:
            page.stop()
        station.close()
        sim.terminate()
        try:
            sim.wait(timeout=20)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()
        log_file.close()
        events_log.close()
        result.wall_s = clock.now_s()
        _report(out, result, tracks, plan, frame, sc, record if feats.world_file else None)
    return result


def _boot_s(station: Station) -> float | None:
    times = [b.boot_s for b in station.fleet.boats.values() if b.boot_s is not None]
    return max(times) if times else None


def _sim_origin() -> tuple[float, float]:
    """Where `corral sim` puts its boats: read off its own ground-truth convention, the
    world's default origin (the same numbers `--record` writes into meta.json)."""
    from sim.formation_truth import default_origin

    return default_origin()


class _Snapshots:
    def __init__(self, directory: Path, station: Station, frame: LocalFrame,
                 region: list[tuple[float, float]], every_s: float) -> None:
        self.dir, self.station, self.frame, self.region = directory, station, frame, region
        self.every_s = every_s
        self.plan: planning.StationPlan | None = None
        self._next_s = station.now_s() + every_s
        self.count = 0

    def maybe(self) -> None:
        if self.station.now_s() >= self._next_s:
            self._next_s = self.station.now_s() + self.every_s
            self.take("t")

    def take(self, label: str) -> Path:
        from mission.station.snapshots import station_scene

        scene = station_scene(self.station, self.plan,
                              f"{label}: t = {self.station.now_s():.0f} s (as reported)")
        scene.region = self.region
        self.count += 1
        return draw_map(self.dir / f"{self.count:03d}-{label}.png", scene, self.frame)


def _report(out: Path, result: DemoResult, tracks: Tracks, plan, frame: LocalFrame,  # type: ignore[no-untyped-def]
            sc: Scenario, record: Path | None) -> None:
    """The figures that need ground truth, then the summary files."""
    truth = None
    if record is not None and (record / "meta.json").exists():
        from sim import formation_truth

        truth = formation_truth.read(record)
        last = truth.last_with_oil()
        if last is not None:
            result.oil_contained = last.contained_fraction
            tf = LocalFrame(*truth.origin_lat_lon_deg)

            def ll(en: tuple[float, float]) -> tuple[float, float]:
                return tf.to_lat_lon(en[1], en[0])

            scene = MapScene(
                boats=[{"system_id": s, "lat_deg": tf.to_lat_lon(n, e)[0],
                        "lon_deg": tf.to_lat_lon(n, e)[1], "heading_deg": math.degrees(h)}
                       for s, (n, e, h) in truth.boats_at(last.t_s).items()],
                region=planning.circle_outline(*frame.to_lat_lon(*sc.region_centre_ne_m),
                                               sc.spill_radius_m),
                booms=[[ll(p) for p in b["points_en_m"]] for b in last.booms],
                oil=[ll(p) for p in last.oil_en_m or []],
                title=f"ground truth at t = {last.t_s:.0f} s: ring "
                      f"{'closed' if last.ring_closed else 'open'}, "
                      f"{100 * (last.contained_fraction or 0):.1f} % of the oil inside")
            if plan is not None:
                scene.stations, scene.order = plan.stations, plan.order
            draw_map(out / "maps" / "truth-final.png", scene, frame)
        else:
            result.notes.append("the recording has no oil: containment not measured")
        latched = [la for la in truth.latches if not la.get("refused")]
        result.notes.append(f"ground truth: {len(latched)} latches made, "
                            f"{len(truth.latches) - len(latched)} refused")
    try:
        _plots(out, tracks, plan, frame, truth)
    except Exception as e:  # a plot is not worth losing the summary for
        result.notes.append(f"plots failed: {type(e).__name__}: {e}")
    (out / "summary.json").write_text(json.dumps(result.to_json(), indent=1) + "\n")
    (out / "summary.txt").write_text(result.summary() + "\n")


def _plots(out: Path, tracks: Tracks, plan, frame: LocalFrame, truth) -> None:  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from mission.station.map import boat_colour

    by_boat: dict[int, list[tuple[float, float, float]]] = {}
    for t, sid, lat, lon, _h in tracks.rows:
        n, e = frame.to_ne_m(lat, lon)
        by_boat.setdefault(sid, []).append((t, n, e))
    fig = Figure(figsize=(7, 7), dpi=100)
    ax = fig.add_subplot()
    for sid, rows in sorted(by_boat.items()):
        ax.plot([r[2] for r in rows], [r[1] for r in rows], color=boat_colour(sid), lw=1.2,
                label=f"boat {sid} (reported)")
    if truth is not None and truth.tracks:
        tf = LocalFrame(*truth.origin_lat_lon_deg)
        for sid, rows in truth.tracks.items():
            pts = [frame.to_ne_m(*tf.to_lat_lon(n, e)) for _t, n, e, _h in rows]
            ax.plot([p[1] for p in pts], [p[0] for p in pts], color=boat_colour(sid), lw=0.6,
                    ls="--")
    if plan is not None:
        for sid, (lat, lon) in plan.stations.items():
            n, e = frame.to_ne_m(lat, lon)
            ax.plot([e], [n], "x", color=boat_colour(sid))
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("tracks: solid as reported over MAVLink, dashed ground truth")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")
    fig.savefig(out / "trajectories.png")

    fig = Figure(figsize=(8, 4.5), dpi=100)
    ax = fig.add_subplot()
    if plan is not None:
        order = plan.order
        pairs = [(order[k], order[k - 1]) for k in range(1, len(order))] + [(order[-1], order[0])]
        for docker, target in pairs:
            a, b = by_boat.get(docker, []), {round(r[0]): r for r in by_boat.get(target, [])}
            ts, ds = [], []
            for t, n, e in a:
                r = b.get(round(t))
                if r is not None:
                    ts.append(t)
                    ds.append(math.hypot(n - r[1], e - r[2]))
            ax.plot(ts, ds, color=boat_colour(docker), label=f"{docker} → {target}")
    ax.set_xlabel("boat time (s)")
    ax.set_ylabel("range to docking target (m)")
    ax.set_title("docking: each docker's range to its target, from reported positions")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.savefig(out / "docking.png")


def _exit_on_signal(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral demo", description=__doc__.splitlines()[0])
    p.add_argument("--boats", type=int_in(2, 50), default=6)
    p.add_argument("--seed", type=int_in(0, 2**31), default=7)
    p.add_argument("--speedup", type=finite_float(0.0), default=None,
                   help="simulation speed-up (default 0: as fast as the machine goes; 2 "
                        "with --web, to be watched)")
    p.add_argument("--gps", choices=("rtk", "standard"), default="rtk",
                   help="the boats' receivers (default rtk: a ring a few metres across "
                        "needs centimetres; the standard ±3 m class tears it)")
    p.add_argument("--web", action="store_true",
                   help="also show it in the station's web page (corral station serve's), "
                        "on 127.0.0.1; the address with its token is printed")
    p.add_argument("--scenario", default="river")
    p.add_argument("--no-vision", action="store_true", help="no cameras or vision on the boats")
    p.add_argument("--boom-length", type=finite_float(1.0, 100.0), default=BOOM_LENGTH_M)
    p.add_argument("--timeout", type=finite_float(10.0), default=600.0,
                   help="wall seconds for the boats to reach station, and again to close")
    p.add_argument("--after-close", type=finite_float(0.0), default=60.0,
                   help="simulated seconds to keep the ring closed before measuring the oil")
    p.add_argument("--drift", type=finite_float(0.0, 5.0), default=DRIFT_M_S, metavar="M_S",
                   help=f"the operator's estimate of the oil's drift (default {DRIFT_M_S}, "
                   f"toward {DRIFT_TOWARD_DEG:g} deg: the river's)")
    p.add_argument("--lead", type=finite_float(0.0, 3600.0), default=LEAD_S, metavar="S",
                   help=f"ring the water the oil will reach this many seconds on "
                   f"(default {LEAD_S:g})")
    p.add_argument("--oil-from-start", action="store_true",
                   help="the oil in the water from the start, drifting (0.23 m/s in river: "
                        "it passes before the chain closes); by default it goes in inside "
                        "the ring when it closes, which tests that the ring holds it")
    p.add_argument("--out", type=Path, default=Path("demo-report"), help="report folder")
    args = p.parse_args(argv)
    # SIGTERM (a service manager, a test's terminate()) would end the process without
    # running `run`'s cleanup, leaving the simulator it started running for ever: make
    # it an exit that unwinds, as Ctrl-C's KeyboardInterrupt does.
    signal.signal(signal.SIGTERM, _exit_on_signal)
    print(f"corral demo: {args.boats} boats, {args.scenario}, report in {args.out}/", flush=True)
    speedup = args.speedup if args.speedup is not None else (2.0 if args.web else 0.0)
    r = run(args.out, args.boats, args.seed, speedup, args.scenario, not args.no_vision,
            args.boom_length, drift_m_s=args.drift, lead_s=args.lead,
            form_timeout_s=args.timeout, after_close_s=args.after_close,
            oil_at_close=not args.oil_from_start, web=args.web, gps=args.gps)
    print("\n--- summary\n" + r.summary())
    print(f"--- report: {args.out}/ (summary.txt, maps/, trajectories.png, docking.png, tlogs/)")
    # The demo's job is to run the scenario and say what happened: a ring that did not
    # close (a dock lost its target) is a result, told in the summary, not a broken run.
    # It fails only when the scenario could not run: boats that never came up, or no plan.
    return 0 if r.boats_found == args.boats and (r.planned or r.features.missing()) else 1
