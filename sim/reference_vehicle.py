"""A reference vehicle built from MAVSDK's own C++ server plugins, for `corral bench`.

MissionRawServer and ParamServer of the mavsdk package, serving the same parameter
set as Corral, on a udpout link: what the C++ library does with the same client is
the yardstick for Corral's transfer times. Run as
`python -m sim.reference_vehicle --gcs-port PORT`.
"""

from __future__ import annotations

import argparse
import signal

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw_server import MissionRawServer
from mavsdk.plugins.param_server import ParamServer

from companion.clock import WallClock
from params import ParamType
from params.catalog import all_params


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--gcs-port", type=int, required=True)
    p.add_argument("--system-id", type=int, default=1)
    args = p.parse_args(argv)
    config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    config.system_id = args.system_id
    config.component_id = 1
    mavsdk = Mavsdk(config)
    mavsdk.add_any_connection(f"udpout://127.0.0.1:{args.gcs_port}")
    server = mavsdk.server_component()
    params = ParamServer(server)
    for d in all_params():
        if d.type is ParamType.INT32:
            params.provide_param_int(d.name, int(d.default))
        else:
            params.provide_param_float(d.name, float(d.default))
    missions = MissionRawServer(server)
    missions.subscribe_incoming_mission(lambda *a: None)
    running = [True]
    signal.signal(signal.SIGTERM, lambda *_: running.__setitem__(0, False))
    signal.signal(signal.SIGINT, lambda *_: running.__setitem__(0, False))
    print("reference vehicle up", flush=True)
    clock = WallClock()
    while running[0]:
        clock.sleep_s(0.1)
    mavsdk.destroy()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
