"""SITL through the CAN path: as deterministic as the in-process boards, and the same boat.

The readings cross the bus quantised to DroneCAN's field types (float16 IMU and field,
1e-8° positions), so the trajectory departs from the in-process one by little, not by
nothing: judged against the in-process run of the same seed, in metres.
"""

from __future__ import annotations

import math
from pathlib import Path

from autopilot_bridge.link import open_link
from companion.modes import Mode
from sim.sitl import Sitl
from tests.sitl.sim_process import free_udp_port


def drive(can_bus: bool, seed: int) -> list[tuple[float, float, float]]:
    sitl = Sitl(1, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=seed,
                speedup=0.0, can_bus=can_bus)
    ap = sitl.boats[0].autopilot
    sitl.run(2.0)  # a fix, and home
    assert ap.set_mode(Mode.MANUAL).accepted and ap.arm(force=True).accepted
    track = []
    for _ in range(8):
        ap.manual_control(0.8, 0.3)  # ahead, turning to starboard: a GCS's sticks
        sitl.run(0.5)
        n, e = sitl.world.boats[0].north_east_m
        track.append((n, e, sitl.world.boats[0].hull.heading_rad))
    sitl.close()
    return track


def test_same_seed_through_can_gives_the_same_track_bit_for_bit() -> None:
    assert drive(True, 3) == drive(True, 3)


def test_the_can_path_flies_the_boat_the_in_process_boards_fly() -> None:
    can_track, direct = drive(True, 3), drive(False, 3)
    n, e, _ = direct[-1]
    assert math.hypot(n, e) > 2.0  # it went somewhere
    for (n1, e1, h1), (n2, e2, h2) in zip(can_track, direct, strict=True):
        assert math.hypot(n1 - n2, e1 - e2) < 0.05
        assert abs(math.remainder(h1 - h2, 2 * math.pi)) < math.radians(1)


def test_the_bus_log_beside_the_tlog_is_the_same_every_run(tmp_path: Path) -> None:
    def bus_log(name: str) -> list[str]:
        sitl = Sitl(1, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=4,
                    speedup=0.0, can_bus=True, tlog_path=tmp_path / f"{name}.tlog")
        sitl.run(2.0)
        sitl.close()
        lines = (tmp_path / f"{name}.can.log").read_text().splitlines()
        return [line.split(" ", 2)[0] + " " + line.split(" ", 2)[2] for line in lines]

    a, b = bus_log("a"), bus_log("b")  # channel names aside (two SITLs in one process)
    assert len(a) > 1000 and a == b
