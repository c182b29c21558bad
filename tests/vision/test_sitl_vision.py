"""Four simulated boats with cameras and the companion's vision, in lock-step SITL.

In a column each boat looks for the next one ahead (the last for the first, behind it:
out of sight). Truth is each camera's own ground truth for the boat it looks for.
"""

from __future__ import annotations

import math

from autopilot_bridge.link import free_loopback_port, open_link
from sim.bench_vision import column
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl
from tests.vision.scenes import on_target


def test_each_boat_finds_the_boat_ahead_and_reports_its_bearing_and_range() -> None:
    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    sitl = Sitl(4, [link], seed=2, speedup=0.0, vision=True, scenario=SCENARIOS["river"])
    column(sitl)
    try:
        sitl.run(3.0)
        assert sitl.runner.tick_faults == 0
        for i, boat in enumerate(sitl.boats):
            vision = boat.autopilot.vision
            assert vision is not None and vision.frames >= 29
            report = vision.report
            truth = {t.boat_index: t for t in sitl.frame_sources[i].truth}.get((i + 1) % 4)
            if i == 3:  # looks for boat 0, astern of it
                assert truth is None and not report.found
                continue
            assert truth is not None and report.found, f"boat {i}"
            assert on_target(report, truth, slack=0.0), f"boat {i}"
            assert report.bearing_rad is not None and report.range_m is not None
            assert abs(report.bearing_rad - truth.bearing_rad) < math.radians(3), f"boat {i}"
            assert abs(report.range_m - truth.range_m) / truth.range_m < 0.15, f"boat {i}"
            assert report.age_s(sitl.world.time_s) <= 0.1 + 1e-9
    finally:
        sitl.close()
