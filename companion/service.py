"""`corral run`: the onboard companion service.

`--config FILE` (TOML) names the boards, the links and where state is kept:

    [boards]
    kind = "sim"            # "sim" (default) or "can"
    can_channel = "can0"    # for kind = "can"
    [links]
    urls = ["udpin:0.0.0.0:14550", "/dev/ttyUSB0:57600"]
    [state]
    dir = "/var/lib/corral"

With no boards configured it runs one simulated boat in real time. The CAN boards
are a later issue: asking for them now is a clear error, not a silent fallback.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

from autopilot_bridge.link import LinkError

DEFAULT_LINK = "udpin:0.0.0.0:14550"


class ConfigError(ValueError):
    pass


def load_config(path: Path) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None  # tomllib's message names line and column
    except OSError as e:
        raise ConfigError(f"{path}: {e.strerror}") from None


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral run", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help="TOML file naming boards, links and state")
    p.add_argument("--link", action="append", metavar="URL", help="extra link, repeatable")
    args = p.parse_args(argv)
    try:
        config = load_config(args.config) if args.config else {}
        boards = config.get("boards", {}).get("kind", "sim")
        urls = list(config.get("links", {}).get("urls", [])) + (args.link or [])
        state_dir = Path(config.get("state", {}).get("dir", "state/run"))
        if boards == "can":
            raise ConfigError("boards.kind = 'can': the CAN boards driver is not built yet")
        if boards != "sim":
            raise ConfigError(f"boards.kind = {boards!r}: expected 'sim' or 'can'")
    except ConfigError as e:
        print(f"corral run: {e}", file=sys.stderr)
        return 2
    from sim import cli as sim_cli  # the simulated boards: only when asked for

    sim_args = ["--boats", "1", "--speedup", "1", "--state-dir", str(state_dir)]
    for url in urls or [DEFAULT_LINK]:
        sim_args += ["--gcs", url]
    try:
        return sim_cli.main(sim_args)
    except LinkError as e:
        print(f"corral run: {e}", file=sys.stderr)
        return 2
