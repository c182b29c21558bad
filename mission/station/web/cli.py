"""`corral station serve`: the monitoring station as a web page on this machine's network.

Bound to 127.0.0.1 unless told otherwise; on any other interface it needs a token
(`--token-file`, or CORRAL_STATION_TOKEN). On loopback without one it makes one up and
prints the page's address with it: commands are never taken from a page without it.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from companion.arguments import int_in

DEFAULT_LINK = "udpin:127.0.0.1:14550"
DEFAULT_PORT = 8765
TOKEN_ENV = "CORRAL_STATION_TOKEN"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="corral station serve", description=__doc__.splitlines()[0])
    p.add_argument("--link", default=DEFAULT_LINK,
                   help=f"the fleet's MAVLink link (default {DEFAULT_LINK})")
    p.add_argument("--host", default="127.0.0.1",
                   help="the interface to serve on (default 127.0.0.1; others need a token)")
    p.add_argument("--port", type=int_in(0, 65535), default=DEFAULT_PORT,
                   help=f"the TCP port (default {DEFAULT_PORT}; 0: any free one)")
    p.add_argument("--token-file", type=Path, metavar="FILE",
                   help=f"the page's token (first line of FILE; or ${TOKEN_ENV})")
    p.add_argument("--reference", metavar="LAT,LON",
                   help="the map's reference point (default: the first boat heard)")
    p.add_argument("--plan", type=Path, metavar="DIR",
                   help="a plan directory (`corral station plan`) to start with")
    p.add_argument("--frames-dir", type=Path, metavar="DIR",
                   help="where the vehicles write their camera snapshots (`corral sim "
                        "--state-dir`, on this machine): the camera views' pictures")
    p.add_argument("--truth-dir", type=Path, metavar="DIR",
                   help="a `corral sim --record` folder: booms and oil from its ground truth")
    p.add_argument("--log", type=Path, metavar="FILE",
                   help="append the command log (who sent what) here too")
    return p


def _token(args: argparse.Namespace) -> str | None:
    if args.token_file is not None:
        try:
            lines = args.token_file.read_text().splitlines()
        except OSError as e:
            raise ValueError(f"--token-file {args.token_file}: {e.strerror or e}") from e
        if not lines or not lines[0].strip():
            raise ValueError(f"--token-file {args.token_file}: empty")
        return lines[0].strip()
    return os.environ.get(TOKEN_ENV) or None


def _reference(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError as e:
        raise ValueError(f"--reference {text!r}: want LAT,LON") from e
    if not (-90 < lat < 90 and -180 <= lon <= 180):
        raise ValueError(f"--reference {text!r}: not a position")
    return lat, lon


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _serve(args)
    except ValueError as e:
        print(f"corral station serve: {e}", file=sys.stderr)
        return 2


def _serve(args: argparse.Namespace) -> int:
    from mission.station.web.bridge import StationBridge
    from mission.station.web.server import make_server

    token = _token(args)
    reference = _reference(args.reference)
    if args.log is not None:
        handler = logging.FileHandler(args.log)
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
        logging.getLogger("corral.station.web").addHandler(handler)
    logging.getLogger("corral.station.web").setLevel(logging.INFO)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    from mission.station.web.access import Access

    Access.for_host(args.host, token)  # refuse a bad access set-up before opening the link
    bridge = StationBridge.open(args.link, reference=reference, frames_dir=args.frames_dir,
                                truth_dir=args.truth_dir)
    try:
        if args.plan is not None:
            bridge.load_plan_dir(args.plan)
        server = make_server(bridge, args.host, args.port, token)
    except ValueError:
        bridge.stop()
        raise
    bridge.start()
    shown = server.url if token else server.url_with_token
    print(f"corral station serve: fleet on {args.link}; open {shown}", flush=True)
    try:
        server.run()
    except KeyboardInterrupt:
        pass
    finally:
        bridge.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
