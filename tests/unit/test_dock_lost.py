"""DOCK after the camera loses an acquired target: loop B flies on the partner's own
position reports while they are fresh, and the dock aborts only once they are stale too."""

from __future__ import annotations

import math

from companion.docking.dock_mode import DockLoop
from companion.docking.partners import Partners
from companion.geo import LocalFrame
from companion.navigation import BodyState, Navigation, SensorAges
from companion.setpoints import HeadingSpeed
from companion.vision.pipeline import TargetReport
from params import ParamStore
from params.catalog import all_params

PARTNER = 2
LAT, LON = 30.6190, -96.3390


def state(t_s: float) -> BodyState:
    return BodyState(t_s, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, SensorAges(0.0, 0.0, 0.0))


def acquired_then_lost(reports_every_s: float | None) -> tuple[DockLoop, list[float]]:
    """A dock that sees the partner 3 m out at t = 0, then never again; the partner's
    GLOBAL_POSITION_INT (3 m north) heard every `reports_every_s` (None: never after 0)."""
    params = ParamStore(all_params(), None)
    partners = Partners()
    north_lat = LAT + 3.0 / 111_320.0
    partners.heard(PARTNER, north_lat, LON, 0.0)
    seen = TargetReport(True, 0.0, (320.0, 240.0), (300, 200, 340, 280), 3.0, 0.0)
    report = [seen]
    nav = Navigation()
    nav.filter.frame = LocalFrame(LAT, LON)  # as after her first fix, here
    dock = DockLoop(PARTNER, 60.0, 0.0, nav, params, partners, lambda: 0.4,
                    lambda: report[0], lambda: False)
    dock.update(state(0.0))
    assert dock.acquired
    report[0] = TargetReport(False, 0.1)
    ends = []
    t = 0.0
    while t < 20.0 and dock.end is None:
        t = round(t + 0.1, 1)
        if reports_every_s is not None and math.isclose(t % reports_every_s, 0.0, abs_tol=1e-6):
            partners.heard(PARTNER, north_lat, LON, t)
        sp = dock.update(state(t))
        if dock.end is None and reports_every_s is not None:
            assert isinstance(sp, HeadingSpeed)  # steering on the reports, not stopped
    if dock.end is not None:
        ends.append(dock.end.time_s)
    return dock, ends


def test_with_fresh_position_reports_a_lost_target_is_still_docked_with_on_them() -> None:
    dock, ends = acquired_then_lost(reports_every_s=0.5)
    assert ends == []  # 20 s unseen (DOCK_ABORT_S is 5 s), and still docking on loop B
    assert dock.switch.loop.value == "B"


def test_with_stale_reports_too_the_dock_aborts_as_target_lost() -> None:
    dock, ends = acquired_then_lost(reports_every_s=None)
    assert dock.end is not None and not dock.end.success
    assert "lost" in dock.end.reason
    # Unseen for DOCK_ABORT_S (5 s) once its last report (t = 0) was DOCK_GPS_STALE (3 s) old.
    assert 5.0 < ends[0] <= 5.2
