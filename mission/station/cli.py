"""`corral station plan|deploy|watch`: the monitoring station from the command line.

plan    a spill region (GeoJSON, or a circle) and the boats (given, or discovered on the
        link) -> a plan directory: plan.json, formation.geojson, boat-<id>.plan, plan.png
deploy  a plan directory -> find the boats, upload, check by download, arm, AUTO, wait on
        station, start the chain formation, and follow it with the live display
watch   the live display only (any fleet on the link), optionally a map picture
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from companion.arguments import finite_float, int_in

DEFAULT_LINK = "udpin:127.0.0.1:14550"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="corral station", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    sub.add_parser("serve", add_help=False,
                   help="the station as a web page (corral station serve --help)")
    plan = sub.add_parser("plan", help="plan a formation round a spill region")
    where = plan.add_mutually_exclusive_group(required=True)
    where.add_argument("--region", type=Path, metavar="FILE.geojson",
                       help="the spill region (a Polygon)")
    where.add_argument("--circle", metavar="LAT,LON,RADIUS_M", help="a circular region")
    plan.add_argument("--boats", metavar="ID:LAT,LON;...",
                      help="the boats' system ids and positions (default: discover them)")
    plan.add_argument("--discover", type=int_in(2, 50), metavar="N",
                      help="discover N boats on --link for their positions")
    plan.add_argument("--boom-length", type=finite_float(0.0, low_inclusive=False),
                      required=True, metavar="M", help="boom per boat (m)")
    plan.add_argument("--current-toward-deg", type=finite_float(-360.0, 360.0), metavar="DEG",
                      help="where the current flows to (deg true): the ring closes upstream")
    plan.add_argument("--formation-id", type=int_in(1, 255), default=1)
    plan.add_argument("--out", type=Path, required=True, help="the plan directory to write")
    dep = sub.add_parser("deploy", help="upload, check, arm and start a planned formation")
    dep.add_argument("--plan", type=Path, required=True, help="a plan directory")
    dep.add_argument("--no-start", action="store_true",
                     help="stop after AUTO (the boats sail to their stations and wait)")
    dep.add_argument("--follow-s", type=finite_float(0.0), default=1800.0,
                     help="follow the formation this long after its start (default 1800)")
    watch = sub.add_parser("watch", help="the live display of every boat on the link")
    watch.add_argument("--plan", type=Path, help="a plan directory, to show steps and stations")
    watch.add_argument("--duration", type=finite_float(0.0, low_inclusive=False),
                       help="stop after this many seconds (default: until Ctrl-C)")
    watch.add_argument("--map", type=Path, metavar="FILE.png",
                       help="write the map picture here when done")
    for s in (plan, dep, watch):
        s.add_argument("--link", default=DEFAULT_LINK,
                       help=f"the fleet's MAVLink link (default {DEFAULT_LINK})")
        s.add_argument("--plain", action="store_true",
                       help="print events as lines instead of the live table")
    return p


def main(argv: list[str]) -> int:
    if argv[:1] == ["serve"]:  # the web page: its own options (mission.station.web.cli)
        from mission.station.web.cli import main as serve

        return serve(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        return {"plan": _plan, "deploy": _deploy, "watch": _watch}[args.action](args)
    except ValueError as e:  # bad files and numbers: one line, nothing half-written kept
        print(f"corral station {args.action}: {e}", file=sys.stderr)
        return 2


def _station(args: argparse.Namespace, printer=None):  # type: ignore[no-untyped-def]
    from mission.station.link import FleetLink
    from mission.station.station import Station

    return Station(FleetLink(args.link), on_event=printer)


def _boats_arg(text: str) -> list[tuple[int, float, float]]:
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        try:
            sid, _, pos = part.partition(":")
            lat, lon = (float(v) for v in pos.split(","))
            out.append((int(sid), lat, lon))
        except ValueError as e:
            raise ValueError(f"--boats {part!r}: want ID:LAT,LON") from e
    return out


def _plan(args: argparse.Namespace) -> int:
    from mission.station import planning
    from mission.station.map import MapScene, draw_map
    from mission.station.snapshots import reference_frame

    if args.region is not None:
        spec = planning.RegionSpec(args.region.stem,
                                   geojson=planning.read_geojson(args.region))
    else:
        try:
            lat, lon, r = (float(v) for v in args.circle.split(","))
        except ValueError as e:
            raise ValueError(f"--circle {args.circle!r}: want LAT,LON,RADIUS_M") from e
        if not r > 0:
            raise ValueError(f"--circle: radius {r} m must be > 0")
        spec = planning.RegionSpec("circle", circle=(lat, lon, r))
    if args.boats:
        boats = _boats_arg(args.boats)
    elif args.discover:
        st = _station(args)
        try:
            ids = st.discover(args.discover, 60.0, ready=False)
            boats = [(s, st.fleet.boats[s].lat_deg, st.fleet.boats[s].lon_deg) for s in ids]
        finally:
            st.close()
        if len(boats) < args.discover:
            raise ValueError(f"--discover {args.discover}: found only {len(boats)} boat(s)")
    else:
        raise ValueError("give --boats or --discover N")
    toward = None if args.current_toward_deg is None else math.radians(args.current_toward_deg)
    try:
        plan, fp = planning.plan_formation(spec, boats, args.boom_length, len(boats),
                                           args.formation_id, toward)
    except planning.PlanningUnavailable as e:
        print(f"corral station plan: {e}", file=sys.stderr)
        return 2
    planning.write_plan_dir(args.out, plan, fp)
    scene = MapScene(boats=[{"system_id": s, "lat_deg": la, "lon_deg": lo, "heading_deg": None}
                            for s, la, lo in boats],
                     stations=plan.stations, order=plan.order, region=plan.region,
                     title=f"plan: {len(boats)} boats, boom {plan.boom_length_m:g} m")
    draw_map(args.out / "plan.png", scene, reference_frame(scene))
    print(f"corral station plan: {len(boats)} boats, chain order "
          f"{' -> '.join(map(str, plan.order))} -> {plan.order[0]}; wrote {args.out}/")
    return 0


def _printer(plain: bool):  # type: ignore[no-untyped-def]
    if not plain:
        return None
    from mission.station.view import event_line

    return lambda ev: print(event_line(ev), flush=True)


def _deploy(args: argparse.Namespace) -> int:
    from mission.station import planning
    from mission.station.deploy import deploy

    plan = planning.read_plan_dir(args.plan)
    st = _station(args, _printer(args.plain))
    try:
        d = deploy(st, plan, start=not args.no_start)
        if d.failure is not None:
            print(f"corral station deploy: {d.failure}", file=sys.stderr)
            return 1
        if args.no_start:
            print(f"corral station deploy: {len(plan.missions)} boats in AUTO, missions "
                  "identical; start the chain with `corral station deploy` without --no-start")
            return 0
        closed = _live(st, args.plain, args.follow_s, lambda: (
            st.formation.ring_closed_s is not None or st.formation.failure is not None))
        f = st.formation
        if closed and f.ring_closed_s is not None:
            print(f"corral station deploy: ring closed {f.ring_closed_s - d.start_s:.0f} s "
                  f"after the start; dockings {st.dockings()}")
            return 0
        print(f"corral station deploy: ring NOT closed: {f.failure or 'time is up'}",
              file=sys.stderr)
        return 1
    finally:
        st.close()


def _live(st, plain: bool, duration_s: float | None, done) -> bool:  # type: ignore[no-untyped-def]
    """Pump the station with the live table until `done()` or the time is up."""
    end = None if duration_s is None else st.now_s() + duration_s
    try:
        if plain:
            while not done() and (end is None or st.now_s() < end):
                st.pump(0.1)
            return done()
        from rich.live import Live

        from mission.station.view import screen

        with Live(screen(st.snapshot(), st.events), refresh_per_second=4) as live:
            while not done() and (end is None or st.now_s() < end):
                st.pump(0.1)
                live.update(screen(st.snapshot(), st.events))
        return done()
    except KeyboardInterrupt:
        return done()


def _watch(args: argparse.Namespace) -> int:
    st = _station(args, _printer(args.plain))
    plan = None
    if args.plan is not None:
        from mission.station import planning

        plan = planning.read_plan_dir(args.plan)
        st.uploaded.update(plan.missions)
        st.watch_formation(plan.order, plan.missions)
    try:
        _live(st, args.plain, args.duration, lambda: False)
        print(f"corral station watch: {len(st.fleet.boats)} boat(s) heard, "
              f"{st.link.frames_in} frames")
        if args.map is not None:
            from mission.station.snapshots import station_map

            station_map(st, args.map, plan)
            print(f"corral station watch: map written to {args.map}")
    finally:
        st.close()
    return 0
