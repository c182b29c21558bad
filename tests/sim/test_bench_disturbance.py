"""The on/off bench (`sim.bench_disturbance`): its geometry by hand, and a CI-sized run."""

from __future__ import annotations

import math
import statistics

from sim.bench_disturbance import RTK_GPS, cross_track_m, leg_cross_track_rms_m


def test_cross_track_is_measured_from_the_leg_the_boat_was_given() -> None:
    """GUIDED's leg starts where the boat was (1 m east of the origin, set there by the
    current) and ends 60 m north of the origin. A point on that line is 0 off it, though
    it lies 0.5 m east of the origin's meridian (what the bench used to measure); a point
    1 m east of the line's midpoint is 1 m × cos(slant) to its right."""
    start, end = (0.0, 1.0), (60.0, 0.0)
    assert abs(cross_track_m(start, end, (30.0, 0.5))) < 1e-12
    slant = math.atan2(1.0, 60.0)
    assert math.isclose(cross_track_m(start, end, (30.0, 1.5)), math.cos(slant), rel_tol=1e-12)
    assert math.isclose(cross_track_m(start, end, (30.0, -0.5)), -math.cos(slant),
                        rel_tol=1e-12)


def test_compensator_shortens_the_cross_track_error_of_a_river_leg() -> None:
    """The on/off comparison of `corral bench --disturbance`, CI-sized: the same four
    seeds of the 60 m leg across the river, RTK GPS (so the GPS's own error does not
    hide the loop's), judged by the simulator's true position against the leg given.

    Measured: on 0.111 / 0.141 / 0.158 / 0.134 m, off 0.150 / 0.147 / 0.193 / 0.187 m,
    0.81× (10 seeds: 0.88×). Bound: 0.92×, and no seed worse. Before Q_ba was raised
    (`companion.disturbance`) the estimate's slow error made the same runs 1.0-1.25×."""
    on = [leg_cross_track_rms_m(seed, True, RTK_GPS) for seed in range(4)]
    off = [leg_cross_track_rms_m(seed, False, RTK_GPS) for seed in range(4)]
    assert statistics.mean(on) < 0.92 * statistics.mean(off), (on, off)
    assert all(a <= b * 1.02 for a, b in zip(on, off, strict=True)), (on, off)
