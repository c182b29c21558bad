"""`corral run`: the onboard companion service.

`--config FILE` (TOML) names the boards, the links and where state is kept:

    [boards]
    kind = "sim"            # "sim" (default) or "can"
    can_channel = "can0"    # for kind = "can"
    [links]
    urls = ["udpin:0.0.0.0:14550", "/dev/ttyUSB0:57600"]
    [state]
    dir = "/var/lib/corral"
    [camera]                # optional: the vision pipeline (companion.vision)
    device = "0"            # V4L2 index, a path, or a GStreamer pipeline string
    reference = "target.png"

Boards backends are found by name in `BOARDS_BACKENDS` and imported only when asked for,
as python-can finds its interfaces: the companion never imports the simulator, yet with
no boards configured `corral run` flies one simulated boat in real time, through the very
runner SITL uses. The CAN boards are a later issue: asking for them is a clear error.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot_bridge.link import LinkError, open_link
from autopilot_bridge.router import Router
from companion.boards import Boards
from companion.camera import CameraConfig
from companion.clock import Clock, WallClock
from companion.runtime import Plant, Runner, build_boat
from companion.vision.pipeline import open_vision

DEFAULT_LINK = "udpin:0.0.0.0:14550"
DEFAULT_STATE_DIR = "state/run"

# name -> (module, factory): the factory takes the [boards] table and returns OpenedBoards.
BOARDS_BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("sim.onboard", "open_simulated_boards"),
}
PLANNED_BACKENDS = {"can": "the CAN boards driver is not built yet"}

# The config schema: table -> key -> (type, description). Unknown keys are errors, so a
# typo such as [link] never runs silently on the default link.
CONFIG_SCHEMA: dict[str, dict[str, tuple[type, str]]] = {
    "boards": {"kind": (str, "boards backend"), "can_channel": (str, "CAN interface")},
    "links": {"urls": (list, "MAVLink connection strings")},
    "state": {"dir": (str, "where parameters and missions are kept")},
    "camera": {"device": (str, "V4L2 index, device or file path, or GStreamer pipeline"),
               "api": (str, "VideoCapture backend: any, v4l2, gstreamer, ffmpeg"),
               "reference": (str, "photo of the target's artwork"),
               "detector": (str, "fast+sift (the paper's) or orb"),
               "scale_table": (str, "scale table file (corral vision calibrate)")},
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


def open_boards(boards_config: dict[str, Any]) -> OpenedBoards:
    kind = boards_config.get("kind", "sim")
    if kind in PLANNED_BACKENDS:
        raise ConfigError(f"boards.kind = {kind!r}: {PLANNED_BACKENDS[kind]}")
    if kind not in BOARDS_BACKENDS:
        raise ConfigError(f"boards.kind = {kind!r}: expected one of "
                          + ", ".join(repr(k) for k in (*BOARDS_BACKENDS, *PLANNED_BACKENDS)))
    module, factory = BOARDS_BACKENDS[kind]
    return getattr(importlib.import_module(module), factory)(boards_config)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral run", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help="TOML file naming boards, links and state")
    p.add_argument("--link", action="append", metavar="URL", help="extra link, repeatable")
    args = p.parse_args(argv)
    try:
        config = load_config(args.config) if args.config else {}
        opened = open_boards(config.get("boards", {}))
    except ConfigError as e:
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
        print(f"corral run: {e}", file=sys.stderr)
        return 2
    wall = WallClock()
    router = Router(links, wall)
    try:
        boat = build_boat(opened.boards, opened.clock, router, wall, state_dir)
    except (ValueError, OSError) as e:  # ParamError and MissionStoreError name their line
        router.close()
        print(f"corral run: {e}", file=sys.stderr)
        return 2
    runner = Runner(router, [boat], opened.clock, speedup=1.0, plant=opened.plant, wall=wall)
    if "camera" in config:
        try:
            boat.autopilot.vision = vision = open_vision(
                config["camera"], CameraConfig.from_params(boat.autopilot.params),
                opened.clock, runner.submit, state_dir / "vision")
        except (ValueError, RuntimeError) as e:  # CameraError, ReferenceError, ScaleTableError
            runner.close()
            print(f"corral run: {e}", file=sys.stderr)
            return 2
        runner.on_tick = vision.step
    signal.signal(signal.SIGTERM, lambda *_: runner.stop())
    signal.signal(signal.SIGINT, lambda *_: runner.stop())
    print(f"corral run: system id {boat.vehicle.system_id}, boards "
          f"{config.get('boards', {}).get('kind', 'sim')}, on "
          f"{', '.join(str(link.spec) for link in links)}, state in {state_dir}", flush=True)
    try:
        runner.run()
    finally:
        runner.close()
        if boat.autopilot.vision is not None:
            boat.autopilot.vision.close()
    return 0
