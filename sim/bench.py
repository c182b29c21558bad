"""`corral bench`: the benchmark table. Figures and ratios only; nothing here passes or fails.

Rows:
* sim real-time factor, one boat with the companion in the loop (speedup 0);
* with `--can`, the CAN driver's frames/s and SITL through the CAN path (`sim.bench_can`);
* `--disturbance`: the compensator on against off (`sim.bench_disturbance`);
* mission upload and download of 100 items over loopback UDP, and a full parameter
  download, each by the same MAVSDK client against `corral sim` (real time, as a
  boat runs) and against a reference vehicle built from MAVSDK's own C++ server
  plugins (`sim.reference_vehicle`) in the same run, with the ratio between them. The two
  vehicles take turns (`--rounds`, each a fresh process and `--reps` transfers): a row
  gives the median of the rounds' medians, and the ratio is the median of the ratios
  within each round, so a machine whose load changes mid-run skews neither side;
* the durable write of a 100-item mission, as Corral's upload does it before its ACK
  (the reference keeps the mission in memory only).

`--transfers`: only the transfer rows.

`--formation`: the real-time factor with booms and oil (`sim.bench_formation`).
`--camera-stream`: the loop's tick timing with and without MJPEG clients
(`sim.bench_camera_stream`).

`--lossy`, `--soak` and `--chain` print their own tables instead: the transfers through a
bad radio (`sim.bench_lossy`), the long soak (`sim.soak`), and the chain formation's time
to enclose and success rate for 4, 8 and 16 boats over MAVLink (`sim.bench_chain`).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from autopilot_bridge.link import free_loopback_port, open_link
from companion.arguments import finite_float, int_in
from companion.clock import perf_s
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl

MISSION_ITEMS = 100


def sim_real_time_factor(boats: int, sim_s: float, cameras: bool = False,
                         scenario: str = "lake", can_bus: bool = False) -> float:
    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    sitl = Sitl(boats, [link], seed=1, speedup=0.0, cameras=cameras,
                scenario=SCENARIOS[scenario], can_bus=can_bus)
    try:
        start = perf_s()
        sitl.run(sim_s)
        return sim_s / (perf_s() - start)
    finally:
        sitl.close()


def frame_render_ms(renders: int = 100) -> float:
    """Median time to render one 640×480 frame with four other boats in view, in waves."""
    import math

    from sim.camera import Camera, CameraSpec
    from sim.world import World, WorldSpec

    world = World(WorldSpec(environment=SCENARIOS["choppy"].environment), seed=1)
    me = world.add_boat(0.0, 0.0, 0.0)
    for i in range(4):
        world.add_boat(4.0 + 2.5 * i, -3.0 + 2.0 * i, math.radians(60 * i))
    world.step()
    camera = Camera(world, me, CameraSpec(width_px=640, height_px=480))
    camera.render()
    return _median_ms(camera.render, renders)


def _median_ms(fn: Callable[[], object], reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = perf_s()
        fn()
        times.append((perf_s() - t0) * 1000.0)
    return statistics.median(times)


def _warm_up(action: Callable[[], object], tries: int = 50) -> None:
    """Retry until the client has learnt what it needs (e.g. AUTOPILOT_VERSION's bits)."""
    from companion.clock import WallClock

    for attempt in range(tries):
        try:
            action()
            return
        except Exception:
            if attempt == tries - 1:
                raise
            WallClock().sleep_s(0.1)


def transfer_times(cmd: list[str], port: int, reps: int) -> dict[str, float]:
    """Median ms for each transfer, by one MAVSDK client against the vehicle `cmd` starts."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
    from mavsdk.plugins.param import Param

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = mavsdk.first_autopilot(20.0)
        if system is None:
            raise RuntimeError(f"no vehicle from {' '.join(cmd)}")
        mission, param = MissionRaw(system), Param(system)
        items = [MissionItem(i, 6, 16, 1 if i == 0 else 0, 1, 0.0, 0.0, 0.0, float("nan"),
                             306190000 + 300 * i, -963390000 + 200 * (i % 2), 0.0, 0)
                 for i in range(MISSION_ITEMS)]
        _warm_up(lambda: mission.upload_mission(items))  # discovery and first-use costs
        mission.download_mission()
        param.get_all_params()
        return {
            "upload": _median_ms(lambda: mission.upload_mission(items), reps),
            "download": _median_ms(mission.download_mission, reps),
            "params": _median_ms(param.get_all_params, reps),
        }
    finally:
        mavsdk.destroy()
        proc.terminate()
        proc.wait(timeout=10)


def alternating_transfer_times(rounds: int, reps: int) -> tuple[dict[str, float],
                                                                dict[str, float],
                                                                dict[str, float]]:
    """Corral and the reference in turns, `rounds` times: (Corral's, the reference's,
    ratios), each the median over the rounds (ratios within a round, then their median)."""
    ours: list[dict[str, float]] = []
    theirs: list[dict[str, float]] = []
    for _ in range(rounds):
        with tempfile.TemporaryDirectory(prefix="corral-bench-") as tmp:
            port = free_loopback_port()
            ours.append(transfer_times(corral_command(port, Path(tmp)), port, reps))
        port = free_loopback_port()
        theirs.append(transfer_times(reference_command(port), port, reps))
    keys = ours[0].keys()
    return ({k: statistics.median(o[k] for o in ours) for k in keys},
            {k: statistics.median(t[k] for t in theirs) for k in keys},
            {k: statistics.median(o[k] / t[k] for o, t in zip(ours, theirs, strict=True))
             for k in keys})


def mission_write_ms(reps: int) -> float:
    """Median time of the durable write (synced, with its backup) of a 100-item mission,
    as the store does it before an upload's ACK, in a temporary folder."""
    import math

    from mission.items import MissionItem, MissionType
    from mission.store import MissionStore

    items = [MissionItem(i, 6, 16, 1 if i == 0 else 0, 1, 0.0, 0.0, 0.0, math.nan,
                         306190000 + 300 * i, -963390000 + 200 * (i % 2), 0.0)
             for i in range(MISSION_ITEMS)]
    with tempfile.TemporaryDirectory(prefix="corral-bench-") as tmp:
        store = MissionStore(Path(tmp) / "missions.json")
        return _median_ms(lambda: store.replace(MissionType.MISSION, items), reps)


def _quiet_mavsdk() -> None:
    from mavsdk import log_subscribe

    log_subscribe(lambda *_: True)  # keep MAVSDK's own log lines out of the table


def corral_command(port: int, state_dir: Path) -> list[str]:
    return [sys.executable, "-m", "companion.cli", "sim", "--gcs", f"udpout:127.0.0.1:{port}",
            "--speedup", "1", "--state-dir", str(state_dir)]


def reference_command(port: int) -> list[str]:
    return [sys.executable, "-m", "sim.reference_vehicle", "--gcs-port", str(port)]


def _losses(text: str) -> tuple[float, ...]:
    """`--losses 0,0.25`: each a probability."""
    return tuple(finite_float(0.0, 1.0)(x) for x in text.split(","))


def _fleets(text: str) -> tuple[int, ...]:
    """`--chain-fleets 8,16`: each a fleet the planner takes (2..50 boats)."""
    return tuple(int_in(2, 50)(x) for x in text.split(","))


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral bench", description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int_in(1, 10_000), default=20,
                   help="repetitions per transfer row")
    p.add_argument("--rounds", type=int_in(1, 100), default=3,
                   help="turns of Corral and the reference for the transfer rows")
    p.add_argument("--transfers", action="store_true",
                   help="only the transfer rows: mission upload and download, parameters")
    p.add_argument("--sim-seconds", type=finite_float(0.0, low_inclusive=False), default=120.0,
                   help="simulated time for the real-time-factor row")
    p.add_argument("--lossy", action="store_true",
                   help="only the lossy-link rows (sim.bench_lossy), through the emulator")
    p.add_argument("--tries", type=int_in(1, 10_000), default=20,
                   help="tries per lossy-link cell")
    p.add_argument("--no-radio", action="store_true", help="lossy rows without the 57.6k cap")
    p.add_argument("--can", action="store_true",
                   help="only the CAN rows (sim.bench_can): driver frames/s, SITL through CAN")
    p.add_argument("--soak", action="store_true",
                   help="only the soak (sim.soak): hours of several boats, GCS reconnects, "
                   "link loss and GPS outages; memory, table sizes, heartbeat gaps")
    p.add_argument("--soak-hours", type=finite_float(0.0, low_inclusive=False), default=2.0,
                   help="simulated hours for --soak")
    p.add_argument("--soak-boats", type=int_in(1, 16), default=3, help="boats for --soak")
    p.add_argument("--disturbance", action="store_true",
                   help="only the disturbance-compensator rows (sim.bench_disturbance)")
    p.add_argument("--runs", type=int_in(1, 1000), default=20,
                   help="seeds per compensator on/off cell")
    p.add_argument("--keep-seconds", type=finite_float(0.0, low_inclusive=False),
                   default=600.0, help="simulated station-keeping time per run")
    p.add_argument("--vision", action="store_true",
                   help="only the vision rows (sim.bench_vision): detectors, tracker, loop rate")
    p.add_argument("--vision-table", action="store_true",
                   help="with --vision, also the accuracy table by range")
    p.add_argument("--radio-only", action="store_true", help="lossy rows with the 57.6k cap only")
    p.add_argument("--losses", type=_losses, default=None,
                   help="lossy rows at these loss rates only, e.g. 0,0.25")
    p.add_argument("--jobs", type=int_in(1, 64), default=1,
                   help="lossy-link cells run at once, each in its own process")
    p.add_argument("--formation", action="store_true",
                   help="only the formation rows (sim.bench_formation): 4 boats with booms "
                        "out and 0/200/500 oil particles, real-time factor")
    p.add_argument("--chain", action="store_true",
                   help="only the chain-formation rows (sim.bench_chain): time to enclose "
                   "and success rate for 4, 8 and 16 boats (--chain-fleets), station and sim "
                   "over MAVLink")
    p.add_argument("--chain-runs", type=int_in(1, 100), default=1,
                   help="seeded runs per fleet size for --chain")
    p.add_argument("--chain-fleets", type=_fleets, default=None,
                   help="fleet sizes for --chain, e.g. 8,16 (default 4,8,16)")
    p.add_argument("--camera-stream", action="store_true",
                   help="only the camera-stream rows (sim.bench_camera_stream): 2 boats with "
                        "vision, the loop's tick timing with 0 and 1 stream client per boat")
    args = p.parse_args(argv)
    if args.camera_stream:
        from sim import bench_camera_stream

        bench_camera_stream.run(min(args.sim_seconds, 20.0))
        return 0
    if args.formation:
        from sim import bench_formation

        bench_formation.run(min(args.sim_seconds, 60.0))
        return 0
    if args.chain:
        from sim import bench_chain

        bench_chain.run(args.chain_runs, args.chain_fleets or bench_chain.FLEETS)
        return 0
    if args.can:
        from sim import bench_can

        bench_can.run(min(args.sim_seconds, 30.0))
        return 0
    if args.soak:
        from sim import soak

        report = soak.run(soak.SoakSpec(boats=args.soak_boats,
                                        duration_s=args.soak_hours * 3600.0))
        print(report.table())
        return 0
    if args.disturbance:
        from sim import bench_disturbance

        bench_disturbance.run(args.runs, args.keep_seconds)
        return 0
    if args.vision:
        from sim import bench_vision

        bench_vision.run(table=args.vision_table)
        return 0
    if args.lossy:
        _quiet_mavsdk()
        from sim import bench_lossy

        radios = (False,) if args.no_radio else (True,) if args.radio_only else (False, True)
        losses = bench_lossy.LOSSES if args.losses is None else args.losses
        bench_lossy.run(args.tries, radios, losses=losses, jobs=args.jobs)
        return 0

    rows: list[str] = []
    if not args.transfers:
        # The simulator rows first: MAVSDK's log subscription keeps a thread of its own busy
        # that took about 30 % off the 1-boat real-time factor when it ran beside it.
        rtf = sim_real_time_factor(1, args.sim_seconds)
        camera_rtf = {n: sim_real_time_factor(n, args.sim_seconds / (4 if n > 4 else 1),
                                              cameras=True, scenario="river")
                      for n in (1, 4, 16)}
        render_ms = frame_render_ms()
        rows.append(f"| sim real-time factor, 1 boat, companion in the loop | {rtf:.1f}× | — "
                    "| — |")
        for n, value in camera_rtf.items():
            rows.append(f"| sim real-time factor, {n} boat{'s' if n > 1 else ''}, cameras at "
                        f"10 Hz, river | {value:.1f}× | — | — |")
        rows.append(f"| camera frame render, 640×480, 4 boats in view (median ms) | "
                    f"{render_ms:.2f} | — | — |")
    _quiet_mavsdk()
    ours, reference, ratios = alternating_transfer_times(args.rounds, args.reps)
    write_ms = mission_write_ms(args.reps)

    print("| row | Corral | reference (MAVSDK C++ servers) | ratio |")
    print("|---|---|---|---|")
    for row in rows:
        print(row)
    labels = {"upload": f"mission upload, {MISSION_ITEMS} items (median ms)",
              "download": f"mission download, {MISSION_ITEMS} items (median ms)",
              "params": "full parameter download (median ms)"}
    for key, label in labels.items():
        print(f"| {label} | {ours[key]:.2f} | {reference[key]:.2f} | {ratios[key]:.2f}× |")
    print(f"| of Corral's upload: the durable mission write, {MISSION_ITEMS} items (median ms) "
          f"| {write_ms:.2f} | — (kept in memory) | — |")
    return 0
