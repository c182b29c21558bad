"""`corral demo`: one simulated boat flies a mission over MAVLink, and we say what happened.

Starts `corral sim` as its own process (as a boat's companion would run), talks to
it with a pymavlink ground station on a loopback port, uploads a way-point circle
round a pretend spill, arms, starts the mission, and prints each event as the
vehicle reports it. Until chain formation exists this is the whole scenario.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import free_loopback_port
from companion.clock import WallClock
from companion.geo import LocalFrame, distance_bearing
from mission import patterns
from mission.gcs_client import Gcs


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral demo", description=__doc__.splitlines()[0])
    p.add_argument("--speedup", type=float, default=10.0, help="simulation speed-up")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--waypoints", type=int, default=8)
    args = p.parse_args(argv)

    clock = WallClock()
    port = free_loopback_port()
    with tempfile.TemporaryDirectory(prefix="corral-demo-") as tmp:
        cmd = [sys.executable, "-m", "companion.cli", "sim", "--gcs",
               f"udpout:127.0.0.1:{port}", "--speedup", str(args.speedup), "--seed",
               str(args.seed), "--state-dir", str(Path(tmp) / "state"),
               "--tlog", str(Path(tmp) / "demo.tlog")]
        log_path = Path(tmp) / "sim.log"
        with open(log_path, "wb") as log:
            sim = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
            gcs = Gcs(port)
            try:
                code = _fly(gcs, args, clock)
            finally:
                gcs.close()
                sim.terminate()
                sim.wait(timeout=10)
        if code != 0:
            print("--- corral sim said:\n" + log_path.read_text(errors="replace"))
        return code


def _fly(gcs: Gcs, args: argparse.Namespace, clock: WallClock) -> int:
    def say(text: str) -> None:
        print(f"[{clock.now_s():6.1f} s] {text}", flush=True)

    hb = gcs.heartbeat(20.0)
    if hb is None:
        say("no heartbeat from the simulated boat")
        return 1
    say(f"boat {hb.get_srcSystem()} is up: MAV_TYPE {hb.type} (surface boat), "
        f"mode {hb.custom_mode}")
    if not gcs.wait_ready(20.0):
        say("boat never became ready to arm")
        return 1
    pos = gcs.recv("GLOBAL_POSITION_INT", 5.0)
    say(f"ready to arm at {pos.lat / 1e7:.6f}, {pos.lon / 1e7:.6f}")

    frame = LocalFrame(pos.lat / 1e7, pos.lon / 1e7)  # as a GCS sees it: where the boat is
    items = patterns.perimeter(frame, (25.0, 0.0), 12.0, args.waypoints)
    result = gcs.upload(items)
    say(f"uploaded {len(items)} way-points round a 12 m spill 25 m north of her: "
        f"MISSION_ACK {result} ({'accepted' if result == 0 else 'refused'})")
    if result != M.MAV_MISSION_ACCEPTED:
        return 1
    say(f"arm: MAV_RESULT {gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)}")
    mark = gcs.mark()
    say(f"mission start: MAV_RESULT {gcs.command(M.MAV_CMD_MISSION_START, 0, 0)}")
    reached: set[int] = set()
    shown = mark
    end = clock.now_s() + 600.0 / max(args.speedup, 1.0) + 30.0
    while len(reached) < len(items) and clock.now_s() < end:
        gcs.recv("MISSION_ITEM_REACHED", 1.0, since=shown)
        for msg in gcs.history[shown:]:
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached.add(msg.seq)
                say(f"reached way-point {msg.seq}")
            elif msg.get_type() == "STATUSTEXT":
                say(f"boat says: {msg.text}")
        shown = len(gcs.history)
    last = items[-1]
    pos = gcs.recv("GLOBAL_POSITION_INT", 5.0)
    dist, _ = distance_bearing(pos.lat / 1e7, pos.lon / 1e7, last.x / 1e7, last.y / 1e7)
    say(f"mission {'complete' if len(reached) == len(items) else 'INCOMPLETE'}: "
        f"{len(reached)}/{len(items)} way-points; {dist:.1f} m from the last")
    say(f"disarm: MAV_RESULT {gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)}")
    return 0 if len(reached) == len(items) else 1
