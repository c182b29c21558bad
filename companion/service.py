"""`corral run`: the onboard companion service.

`--config FILE` (TOML) names the boards, the links and where state is kept:

    [boards]
    kind = "sim"            # "sim" (default) or "can"
    can_interface = "socketcan"   # for kind = "can": socketcan, slcan, gs_usb, ...
    can_channel = "can0"
    [links]
    urls = ["udpin:0.0.0.0:14550", "/dev/ttyUSB0:57600"]
    signing_key = "/etc/corral/signing.key"  # optional; else state dir's signing.key
    [state]
    dir = "/var/lib/corral"  # params.parm and missions.json
    [log]
    dir = "/var/log/corral"  # a tlog and a CAN bus log per run, and corral.log
    [camera]                # optional: the vision pipeline (companion.vision)
    device = "0"            # V4L2 index, a path, or a GStreamer pipeline string
    reference = "target.png"
    stream = "0.0.0.0:8554" # optional: the annotated view as MJPEG (companion.video_stream)

`--check` validates the file and the hardware it names (the CAN bus and the nodes on
it, the camera device, the links, the directories, the key file) without starting.
Under systemd (`examples/corral.service`) the loop pings the watchdog every tick.

Boards backends are found by name in `BOARDS_BACKENDS` and imported only when asked for,
as python-can finds its interfaces: the companion never imports the simulator, yet with
no boards configured `corral run` flies one simulated boat in real time, through the very
runner SITL uses. The CAN boards (`companion.can`) load only when asked for.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot_bridge.link import LinkError, open_link
from autopilot_bridge.router import Router
from autopilot_bridge.signing import SigningKeyError
from autopilot_bridge.tlog import TelemetryLog
from companion.boards import Boards
from companion.camera import CameraConfig
from companion.clock import Clock, WallClock
from companion.run_logs import start_run
from companion.runtime import Plant, Runner, attach_camera, build_boat, close_camera
from companion.sd_notify import Notifier, Watchdog, watchdog_period_s
from companion.video_stream import StreamBind, StreamConfigError
from companion.vision.pipeline import open_vision
from params import ParamStore

DEFAULT_LINK = "udpin:0.0.0.0:14550"
DEFAULT_STATE_DIR = "state/run"

# name -> (module, factory): the factory takes the [boards] table and returns OpenedBoards.
BOARDS_BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("sim.onboard", "open_simulated_boards"),
    "can": ("companion.can.service", "open_can_boards"),
}
PLANNED_BACKENDS: dict[str, str] = {}

# The config schema: table -> key -> (type, description). Unknown keys are errors, so a
# typo such as [link] never runs silently on the default link.
CONFIG_SCHEMA: dict[str, dict[str, tuple[type, str]]] = {
    "boards": {"kind": (str, "boards backend"), "can_channel": (str, "CAN interface"),
               "can_interface": (str, "python-can backend"),
               "can_bitrate": (int, "CAN bit rate, bit/s")},
    "links": {"urls": (list, "MAVLink connection strings"),
              "signing_key": (str, "MAVLink signing key file (64 hex digits or passphrase:)")},
    "state": {"dir": (str, "where parameters and missions are kept")},
    "log": {"dir": (str, "where the tlog, the CAN bus log and corral.log go"),
            "keep_runs": (int, "runs of logs kept"),
            "max_bytes": (int, "size at which corral.log rolls over")},
    "camera": {"device": (str, "V4L2 index, device or file path, or GStreamer pipeline"),
               "api": (str, "VideoCapture backend: any, v4l2, gstreamer, ffmpeg"),
               "reference": (str, "photo of the target's artwork"),
               "references": (str, "folder of <sysid>.png: each dock partner's artwork"),
               "detector": (str, "fast+sift (the paper's) or orb"),
               "scale_table": (str, "scale table file (corral vision calibrate)"),
               "stream": (str, "serve the annotated view as MJPEG over HTTP at HOST:PORT "
                               "(e.g. \"0.0.0.0:8554\"), announced over MAVLink"),
               "stream_host": (str, "host name or address the announced stream URI "
                                    "carries (default: the bind address, or this "
                                    "host's name for 0.0.0.0)")},
}


class ConfigError(ValueError):
    pass


@dataclass
class OpenedBoards:
    """What a boards backend hands the runtime: the boards, the clock they run on, and the
    simulated world to advance each tick (None on real hardware)."""

    boards: Boards
    clock: Clock
    plant: Plant | None = None
    configure: Callable[[ParamStore], None] | None = None
    """Called with the boat's parameters once loaded (CAN node ids and rates)."""
    close: Callable[[], None] | None = None
    """Called last, after the thrusters were told to stop (closes a bus, its log)."""


def load_config(path: Path) -> dict[str, Any]:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise ConfigError(f"{path}: {e.strerror}") from None
    except UnicodeDecodeError as e:
        line = path.read_bytes()[: e.start].count(b"\n") + 1
        raise ConfigError(f"{path}:{line}: not UTF-8 text (byte {e.start})") from None
    try:
        config = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None  # tomllib's message names line and column
    check_config(config, path)
    return config


def check_config(config: dict[str, Any], path: Path) -> None:
    for table, value in config.items():
        if table not in CONFIG_SCHEMA:
            raise ConfigError(f"{path}: unknown table [{table}]; expected one of "
                              + ", ".join(f"[{t}]" for t in CONFIG_SCHEMA))
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: {table} must be a table ([{table}])")
        for key, item in value.items():
            if key not in CONFIG_SCHEMA[table]:
                raise ConfigError(f"{path}: unknown key {table}.{key}; expected one of "
                                  + ", ".join(CONFIG_SCHEMA[table]))
            kind, what = CONFIG_SCHEMA[table][key]
            if not isinstance(item, kind):
                raise ConfigError(f"{path}: {table}.{key} ({what}) must be a "
                                  f"{kind.__name__}, not {type(item).__name__}")
    urls = config.get("links", {}).get("urls", [])
    if not all(isinstance(u, str) for u in urls):
        raise ConfigError(f"{path}: links.urls must be a list of strings")
    if "stream" in config.get("camera", {}):
        try:
            StreamBind.parse(config["camera"]["stream"])
        except StreamConfigError as e:
            raise ConfigError(f"{path}: camera.stream: {e}") from None


def open_boards(boards_config: dict[str, Any], bus_log: Path | None = None) -> OpenedBoards:
    """The backend `boards.kind` names; `bus_log` is where a bus backend logs its frames."""
    kind = boards_config.get("kind", "sim")
    if kind in PLANNED_BACKENDS:
        raise ConfigError(f"boards.kind = {kind!r}: {PLANNED_BACKENDS[kind]}")
    if kind not in BOARDS_BACKENDS:
        raise ConfigError(f"boards.kind = {kind!r}: expected one of "
                          + ", ".join(repr(k) for k in (*BOARDS_BACKENDS, *PLANNED_BACKENDS)))
    module, factory = BOARDS_BACKENDS[kind]
    try:
        return getattr(importlib.import_module(module), factory)(boards_config, bus_log)
    except ValueError as e:  # BusError and the like name their key
        raise ConfigError(str(e)) from None


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral run", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help="TOML file naming boards, links and state")
    p.add_argument("--link", action="append", metavar="URL", help="extra link, repeatable")
    p.add_argument("--check", action="store_true",
                   help="validate the config and the hardware it names, then exit")
    args = p.parse_args(argv)
    try:
        config = load_config(args.config) if args.config else {}
        if args.check:
            from companion.run_check import check

            return check(config, args.config)
        check_files(config)
        logs = start_run(Path(config["log"]["dir"]), config["log"].get("keep_runs", 20),
                         config["log"].get("max_bytes", 10_000_000)) \
            if "dir" in config.get("log", {}) else None
        opened = open_boards(config.get("boards", {}), logs.bus_log if logs else None)
    except (ConfigError, OSError) as e:
        print(f"corral run: {e}", file=sys.stderr)
        return 2
    urls = list(config.get("links", {}).get("urls", [])) + (args.link or [])
    state_dir = Path(config.get("state", {}).get("dir", DEFAULT_STATE_DIR))
    links = []
    try:
        for url in urls or [DEFAULT_LINK]:
            links.append(open_link(url))
    except LinkError as e:
        for link in links:
            link.close()
        if opened.close is not None:
            opened.close()
        print(f"corral run: {e}", file=sys.stderr)
        return 2
    wall = WallClock()
    router = Router(links, wall, TelemetryLog(logs.tlog) if logs else None)
    try:
        key_file = config.get("links", {}).get("signing_key")
        boat = build_boat(opened.boards, opened.clock, router, wall, state_dir,
                          signing_key=Path(key_file) if key_file else None)
        if opened.configure is not None:
            opened.configure(boat.autopilot.params)
    except (ValueError, OSError) as e:  # ParamError, MissionStoreError, SigningKeyError
        router.close()
        if opened.close is not None:
            opened.close()
        where = f"links.signing_key = {key_file!r}: " if isinstance(e, SigningKeyError) else ""
        print(f"corral run: {where}{e}", file=sys.stderr)
        return 2
    notifier = Notifier()
    watchdog = Watchdog(notifier, wall, watchdog_period_s())
    runner = Runner(router, [boat], opened.clock, speedup=1.0, plant=opened.plant, wall=wall,
                    on_tick=watchdog.tick)
    if "camera" in config:
        try:
            boat.autopilot.vision = vision = open_vision(
                config["camera"], CameraConfig.from_params(boat.autopilot.params),
                opened.clock, runner.submit, state_dir / "vision")
        except (ValueError, RuntimeError) as e:  # CameraError, ReferenceError, ScaleTableError
            shut_down(opened, runner)
            print(f"corral run: {e}", file=sys.stderr)
            return 2

        if "stream" in config["camera"]:
            try:  # the camera on the network: MJPEG, announced as MAVLink component 100
                attach_camera(boat, StreamBind.parse(config["camera"]["stream"],
                                                     config["camera"].get("stream_host")))
            except StreamConfigError as e:  # the port is taken, the address is not ours
                shut_down(opened, runner)
                vision.close()
                print(f"corral run: {e}", file=sys.stderr)
                return 2

        def tick() -> None:
            watchdog.tick()
            vision.step()

        runner.on_tick = tick
    signal.signal(signal.SIGTERM, lambda *_: runner.stop())
    signal.signal(signal.SIGINT, lambda *_: runner.stop())
    print(f"corral run: system id {boat.vehicle.system_id}, boards "
          f"{config.get('boards', {}).get('kind', 'sim')}, on "
          f"{', '.join(str(link.spec) for link in links)}, state in {state_dir}"
          + (f", logs in {logs.dir}" if logs else ""), flush=True)
    notifier.notify("READY=1")
    try:
        runner.run()
    finally:
        notifier.notify("STOPPING=1")
        shut_down(opened, runner)
        close_camera(boat)
        if boat.autopilot.vision is not None:
            boat.autopilot.vision.close()
    return 0


def shut_down(opened: OpenedBoards, runner: Runner) -> None:
    """SIGTERM's path: thrusters to zero first, then the links and logs flushed and closed."""
    try:
        opened.boards.command_thrusters(0.0, 0.0)
    finally:
        runner.close()  # the router: the tlog is flushed and closed
        if opened.close is not None:
            opened.close()


def check_files(config: dict[str, Any]) -> None:
    """What must exist before a start: the signing key file the config names."""
    key = config.get("links", {}).get("signing_key")
    if key is not None and not Path(key).is_file():
        raise ConfigError(f"links.signing_key = {key!r}: no such file")
