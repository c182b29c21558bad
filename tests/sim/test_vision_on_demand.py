"""`corral sim --vision-on-demand`: a boat's camera is rendered only while it docks (or a
snapshot is asked for, or a stream client watches), so a fleet that mostly waits costs
the cameras of the boats that dock, not one per boat."""

from __future__ import annotations

import math

from autopilot_bridge.link import free_loopback_port, open_link
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl


def column(on_demand: bool) -> Sitl:
    sitl = Sitl(2, [open_link(f"udpout:127.0.0.1:{free_loopback_port()}")], seed=1,
                speedup=0.0, vision=True, scenario=SCENARIOS["calm"],
                vision_on_demand=on_demand)
    for i, boat in enumerate(sitl.world.boats):  # boat 1 behind boat 2, both heading north
        body = boat.hull.body
        body.position = (0.0, 4.0 * i)
        body.angle = math.pi / 2
        boat.hull.after_step = (0.0, 0.0, body.angle)
    return sitl


def test_waiting_boats_render_nothing_and_a_docking_boat_renders_its_camera() -> None:
    sitl = column(on_demand=True)
    try:
        ap = sitl.boats[0].autopilot
        sitl.run(6.0)  # fix and home
        for _ in range(200):  # the partner's GLOBAL_POSITION_INT: streams run on wall time
            if ap.partners.position(2) is not None:
                break
            sitl.run(0.1)
        assert sitl.frames_rendered == 0  # waiting: no camera rendered
        assert ap.arm().accepted and ap.dock(2, 30.0).accepted
        sitl.run(2.0)
        rate_hz = sitl.cameras[0].spec.rate_hz
        # Boat 1's camera alone, at its own rate (to within a frame), while it docks.
        assert abs(sitl.frames_rendered - 2.0 * rate_hz) <= 1
        assert ap.vision is not None and ap.vision.report.found
        ap.cancel_dock()
        sitl.run(0.5)
        before = sitl.frames_rendered
        sitl.run(2.0)
        assert sitl.frames_rendered == before  # HOLD again: nothing more
        ap.vision.request_snapshot()  # a capture asks for the next frame
        sitl.run(0.5)
        assert sitl.frames_rendered == before + 1
    finally:
        sitl.close()


def test_without_the_flag_every_camera_renders_at_its_rate() -> None:
    sitl = column(on_demand=False)
    try:
        sitl.run(2.0)
        rate_hz = sitl.cameras[0].spec.rate_hz
        assert abs(sitl.frames_rendered - 2 * 2.0 * rate_hz) <= 2
    finally:
        sitl.close()
