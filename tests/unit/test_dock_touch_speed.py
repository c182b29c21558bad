"""DOCK's loop A surge near contact: the touch-speed floor ahead, and the blind last metre
capped at it. Judged by hand: the depth law's surge u = λ (Z − Z_d) from the report's range."""

from __future__ import annotations

import math

import pytest

from companion.docking.dock_mode import DockLoop
from companion.docking.partners import Partners
from companion.navigation import BodyState, Navigation, SensorAges
from companion.setpoints import HeadingSpeed
from companion.vision.pipeline import TargetReport
from params import ParamStore
from params.catalog import all_params


class Scene:
    def __init__(self, **values: float) -> None:
        self.params = ParamStore(all_params(), None)
        self.params.set("DOCK_LAW", 1)  # PID: steering aside, its surge is the depth law
        for k, v in values.items():
            self.params.set(k, v)
        partners = Partners()
        partners.heard(2, 0.0, 0.0, 0.0)
        self.report = TargetReport(False, -math.inf)
        self.dock = DockLoop(2, 60.0, 0.0, Navigation(), self.params, partners, lambda: 1.0,
                             lambda: self.report, lambda: False)

    def seen(self, t_s: float, range_m: float | None) -> None:
        self.report = TargetReport(True, t_s, (320.0, 240.0), (300, 200, 340, 280), range_m, 0.0)

    def lost(self, t_s: float) -> None:
        self.report = TargetReport(False, t_s)

    def surge(self, t_s: float) -> float:
        state = BodyState(t_s, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, SensorAges(0.0, 0.0, 0.0))
        sp = self.dock.update(state)
        assert isinstance(sp, HeadingSpeed)
        return sp.surge_m_s


def test_far_the_surge_is_the_depth_law_and_near_never_below_the_touch_speed() -> None:
    s = Scene(DOCK_IBVS_GAIN=1.0, DOCK_SPD_TOUCH=0.4)
    s.seen(0.0, 1.2)
    assert s.surge(0.05) == pytest.approx(1.0 * (1.2 - 0.6))  # 0.6 m/s, above the floor
    s.seen(0.1, 0.8)
    assert s.surge(0.15) == pytest.approx(0.4)  # the law asks 0.2: the floor holds 0.4


def test_blind_after_a_near_sighting_the_last_metre_is_at_the_touch_speed() -> None:
    s = Scene(DOCK_IBVS_GAIN=1.0, DOCK_SPD_TOUCH=0.4)
    s.seen(0.0, 1.5)
    assert s.surge(0.05) == pytest.approx(0.9)
    s.lost(0.1)  # the tracker lets go 1.5 m out
    assert s.surge(0.15) == pytest.approx(0.4)
    s.seen(0.2, None)  # seen again, but too near to range
    assert s.surge(0.25) == pytest.approx(0.4)


def test_a_far_loss_holds_the_last_command_and_zero_touch_is_the_plain_law() -> None:
    s = Scene(DOCK_IBVS_GAIN=1.0, DOCK_SPD_TOUCH=0.4)
    s.seen(0.0, 2.5)
    assert s.surge(0.05) == pytest.approx(1.0)  # clipped to DOCK_SPD_MAX
    s.lost(0.1)
    assert s.surge(0.15) == pytest.approx(1.0)  # 2.5 m out: not the last metre
    plain = Scene(DOCK_IBVS_GAIN=1.0, DOCK_SPD_TOUCH=0.0)
    plain.seen(0.0, 1.5)
    assert plain.surge(0.05) == pytest.approx(0.9)
    plain.lost(0.1)
    assert plain.surge(0.15) == pytest.approx(0.9)
    plain.seen(0.2, 0.7)
    assert plain.surge(0.25) == pytest.approx(0.1)
