"""The on/off bench's own geometry, by hand (`sim.bench_disturbance`)."""

from __future__ import annotations

import math

from sim.bench_disturbance import cross_track_m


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
