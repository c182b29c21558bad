"""`corral sim`: N simulated boats (system ids 1..N), each a MAVLink vehicle on the links."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from autopilot_bridge.link import LinkError
from autopilot_bridge.signing import SigningKeyError
from companion.arguments import MAX_SEED, MAX_SYSTEM_ID, finite_float, int_in
from companion.runtime import SLOW_WORK_LATENCY_S
from companion.video_stream import StreamBind, StreamConfigError
from mission.store import MissionStoreError
from params import ParamError
from sim.scenarios import SCENARIOS
from sim.sensors import GPS_CLASSES
from sim.sitl import Sitl, open_links
from sim.world_file import WorldFileError, load_world

DEFAULT_GCS = "udpout:127.0.0.1:14550"  # where QGroundControl listens


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="corral sim", description=__doc__)
    p.add_argument("--boats", type=int_in(1, MAX_SYSTEM_ID), default=None,
                   help=f"number of boats, 1..{MAX_SYSTEM_ID} (default 1, or as many as "
                        "--world places)")
    p.add_argument("--gcs", action="append", metavar="URL",
                   help=f"link to a GCS or another system, repeatable (default {DEFAULT_GCS})")
    p.add_argument("--speedup", type=finite_float(0.0), default=1.0,
                   help="simulated seconds per wall second; 0 = as fast as possible")
    p.add_argument("--seed", type=int_in(0, MAX_SEED), default=0,
                   help="seed for every random source")
    p.add_argument("--gps-outages-per-h", type=finite_float(0.0), default=None, metavar="RATE",
                   help="random GPS outages per simulated hour, per boat (default 2; 0: none)")
    p.add_argument("--state-dir", type=Path, default=Path("state/sim"),
                   help="where each boat keeps its parameters and missions")
    p.add_argument("--tlog", type=Path, help="write every frame sent and received here")
    p.add_argument("--duration", type=finite_float(0.0, low_inclusive=False),
                   help="stop after this many simulated seconds")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="lake",
                   help="sea state: current, wind, waves, image noise (default lake)")
    p.add_argument("--record", type=Path, metavar="DIR",
                   help="save camera frames and a ground-truth log here")
    p.add_argument("--no-frames", action="store_true",
                   help="with --record: the ground-truth logs only, no camera frames (nor "
                        "the rendering they cost)")
    p.add_argument("--cameras", action="store_true",
                   help="render every boat's camera even when not recording")
    p.add_argument("--can", action="store_true",
                   help="the boats' boards as DroneCAN nodes on a virtual CAN bus, read "
                        "through the companion's CAN driver (bus log beside --tlog)")
    p.add_argument("--boards-on", metavar="INTERFACE:CHANNEL",
                   help="no companion: one boat's boards as DroneCAN nodes on this bus, "
                        "for `corral run` in another process (udp_multicast:239.74.163.2)")
    p.add_argument("--signing-key", type=Path, metavar="FILE",
                   help="MAVLink signing key for every boat: 64 hex digits or 'passphrase: "
                   "TEXT' (default: each boat's signing.key in its state directory, if any)")
    p.add_argument("--gps", choices=sorted(GPS_CLASSES), default="standard",
                   help="the boats' GPS receivers: the paper's ±3 m class (default) or RTK (cm)")
    p.add_argument("--vision-on-demand", action="store_true",
                   help="with --vision: render a boat's camera only while it docks, a "
                        "snapshot is asked for or a stream client watches (big fleets)")
    p.add_argument("--vision", action="store_true",
                   help="run the companion's vision on each boat's camera (boat i looks "
                        "for boat i + 1, then for each dock's partner); "
                        "MAV_CMD_IMAGE_START_CAPTURE saves an annotated JPEG")
    p.add_argument("--detector-latency", type=finite_float(0.0), default=None, metavar="S",
                   help="with --vision: release detections S s of sim time after their "
                        "frame (default 0.3; the paper's detector took 1.0)")
    p.add_argument("--real-latency", action="store_true",
                   help="with --vision: the detector on a worker thread, its real latency")
    p.add_argument("--camera-stream", metavar="HOST:PORT", default="127.0.0.1:0",
                   help="with --vision: where each boat serves its annotated camera view as "
                        "MJPEG over HTTP, announced by MAVLink VIDEO_STREAM_INFORMATION "
                        "(default 127.0.0.1:0: each boat a free loopback port; PORT > 0: "
                        "boat i on PORT + i - 1); 'off' for none")
    p.add_argument("--world", type=Path, metavar="FILE",
                   help="a formation's world (JSON, docs/world-file.md): boats' start "
                        "positions, their boom reels, the spill's oil")
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    world_file = None
    if args.world is not None:
        try:
            world_file = load_world(args.world)
        except WorldFileError as e:
            print(f"corral sim: {e}", file=sys.stderr)
            return 2
        if args.boats is not None and args.boats != len(world_file.boats):
            print(f"corral sim: --boats {args.boats}, but {args.world} places "
                  f"{len(world_file.boats)} boats", file=sys.stderr)
            return 2
        args.boats = len(world_file.boats)
    if args.boats is None:
        args.boats = 1
    if args.boards_on and world_file is not None:
        print("corral sim: --world needs the boats' companions: not with --boards-on",
              file=sys.stderr)
        return 2
    if args.boards_on:
        return boards_only(args)
    camera_stream = None
    if args.vision and args.camera_stream != "off":
        try:
            camera_stream = StreamBind.parse(args.camera_stream)
        except StreamConfigError as e:
            print(f"corral sim: --camera-stream: {e}", file=sys.stderr)
            return 2
    try:
        links = open_links(args.gcs or [DEFAULT_GCS])
    except LinkError as e:
        print(f"corral sim: {e}", file=sys.stderr)
        return 2
    try:
        sitl = Sitl(args.boats, links, seed=args.seed, speedup=args.speedup,
                    state_dir=args.state_dir, tlog_path=args.tlog,
                    scenario=SCENARIOS[args.scenario], cameras=args.cameras,
                    record_dir=args.record, can_bus=args.can, signing_key=args.signing_key,
                    vision=args.vision, gps_outages_per_h=args.gps_outages_per_h,
                    detector_latency_s=None if args.real_latency else (
                        SLOW_WORK_LATENCY_S if args.detector_latency is None
                        else args.detector_latency), world_file=world_file,
                    camera_stream=camera_stream, vision_on_demand=args.vision_on_demand,
                    gps_spec=GPS_CLASSES[args.gps], record_frames=not args.no_frames)
    except (ParamError, MissionStoreError, SigningKeyError, OSError,
            StreamConfigError) as e:  # names the file
        for link in links:
            link.close()
        if isinstance(e, OSError) and e.filename:
            e = f"{e.filename}: {e.strerror}"
        print(f"corral sim: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: sitl.stop())
    signal.signal(signal.SIGINT, lambda *_: sitl.stop())
    ids = ", ".join(str(b.vehicle.system_id) for b in sitl.boats)
    print(f"corral sim: {args.boats} boat(s), system id(s) {ids}, on "
          f"{', '.join(str(link.spec) for link in links)}, speedup {args.speedup:g}, "
          f"scenario {args.scenario}" + (f", recording to {args.record}" if args.record else "")
          + (", boards on CAN" if args.can else "")
          + (f", world {args.world}" if args.world else "")
          + "".join(f", camera {b.vehicle.system_id} {b.vehicle.camera.server.stream_url}"
                    for b in sitl.boats if b.vehicle.camera is not None),
          flush=True)
    try:
        sitl.run(args.duration)
    finally:
        sitl.close()
    return 0


def boards_only(args: argparse.Namespace) -> int:
    from companion.can.bus import BusError, BusSpec
    from sim.can_boards_process import BoardsOnly

    interface, _, channel = args.boards_on.partition(":")
    try:
        sim = BoardsOnly(BusSpec(interface, channel), args.seed, SCENARIOS[args.scenario])
    except BusError as e:
        print(f"corral sim: --boards-on {args.boards_on}: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: sim.stop())
    signal.signal(signal.SIGINT, lambda *_: sim.stop())
    print(f"corral sim: one boat's boards on {interface}:{channel}, no companion, "
          f"scenario {args.scenario}", flush=True)
    try:
        sim.run(args.duration, args.speedup or 1.0)
    finally:
        sim.close()
    return 0
