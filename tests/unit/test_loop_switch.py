"""The two-loop switch: B (GPS) far, A (vision) once the target is seen near, back on a loss."""

import logging

from companion.docking.loop_switch import Loop, LoopSwitch, SwitchConfig
from companion.vision.pipeline import NOT_YET, TargetReport

CFG = SwitchConfig(acquire_range_m=5.0, lost_s=1.5, stale_s=0.5)


def seen(t_s: float, range_m: float) -> TargetReport:
    return TargetReport(True, t_s, (320.0, 240.0), (300, 220, 340, 260), range_m, 0.0)


def test_starts_on_gps_and_stays_while_far_or_unseen():
    sw = LoopSwitch(CFG)
    assert sw.update(NOT_YET, 0.0) is Loop.GPS
    assert sw.update(seen(1.0, 8.0), 1.0) is Loop.GPS  # seen, but too far
    assert sw.update(TargetReport(False, 2.0), 2.0) is Loop.GPS
    assert sw.switches == []


def test_switches_to_vision_near_and_back_after_the_loss_time(caplog):
    sw = LoopSwitch(CFG)
    with caplog.at_level(logging.INFO, logger="corral.docking.switch"):
        assert sw.update(seen(3.0, 4.0), 3.1) is Loop.VISION
        # lost at 3.0 s: still A for 1.5 s, then B
        assert sw.update(TargetReport(False, 3.5), 3.6) is Loop.VISION
        assert sw.update(TargetReport(False, 4.4), 4.5) is Loop.VISION
        assert sw.update(TargetReport(False, 4.5), 4.51) is Loop.GPS
    assert [(e.time_s, e.to) for e in sw.switches] == [(3.1, Loop.VISION), (4.51, Loop.GPS)]
    assert "4.0 m" in sw.switches[0].reason
    assert len([r for r in caplog.records if "outer loop" in r.message]) == 2


def test_a_stale_report_is_no_sighting():
    sw = LoopSwitch(CFG)
    assert sw.update(seen(1.0, 3.0), 1.6) is Loop.GPS  # 0.6 s old > 0.5 s
    assert sw.update(seen(1.0, 3.0), 1.4) is Loop.VISION
    # the same old report keeps coming: no new sighting, so it counts as a loss
    assert sw.update(seen(1.0, 3.0), 2.4) is Loop.VISION
    assert sw.update(seen(1.0, 3.0), 2.6) is Loop.GPS


def test_in_vision_a_far_sighting_keeps_vision():
    sw = LoopSwitch(CFG)
    sw.update(seen(0.0, 4.0), 0.0)
    assert sw.update(seen(2.0, 7.0), 2.0) is Loop.VISION  # seen, backing away: still A
