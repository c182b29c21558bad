"""The PID visual-servo baseline, by hand."""

import pytest

from companion.docking.ibvs import IbvsGains
from companion.docking.pid_servo import PidGains, PidServo

IBVS = IbvsGains(gain_1_s=0.5, standoff_m=0.6, heading_horizon_s=1.0, max_speed_m_s=1.0)


def test_proportional_then_integral_and_derivative_by_hand():
    pid = PidServo(PidGains(kp=2.0, ki=1.0, kd=0.5, i_max_rad_s=10.0), IBVS)
    c = pid.update(0.1, 2.0, capture_s=10.0)
    assert c.yaw_rate_rad_s == pytest.approx(0.2)  # first report: P only
    assert c.surge_m_s == pytest.approx(0.5 * (2.0 - 0.6))
    # 0.2 s later, x = 0.2: P 0.4, I 1·0.2·0.2 = 0.04, D 0.5·(0.1/0.2) = 0.25
    c = pid.update(0.2, 2.0, capture_s=10.2)
    assert c.yaw_rate_rad_s == pytest.approx(0.4 + 0.04 + 0.25)


def test_a_repeated_report_does_not_integrate_twice():
    pid = PidServo(PidGains(kp=0.0, ki=1.0, kd=0.0, i_max_rad_s=10.0), IBVS)
    pid.update(0.5, 2.0, 0.0)
    assert pid.update(0.5, 2.0, 1.0).yaw_rate_rad_s == pytest.approx(0.5)
    assert pid.update(0.5, 2.0, 1.0).yaw_rate_rad_s == pytest.approx(0.5)


def test_integral_is_clamped_and_reset():
    pid = PidServo(PidGains(kp=0.0, ki=1.0, kd=0.0, i_max_rad_s=0.3), IBVS)
    for k in range(20):
        c = pid.update(1.0, 2.0, float(k))
    assert c.yaw_rate_rad_s == pytest.approx(0.3)
    pid.reset()
    assert pid.update(1.0, 2.0, 100.0).yaw_rate_rad_s == 0.0


def test_target_to_port_turns_to_port_and_speed_is_limited():
    pid = PidServo(PidGains(1.5, 0.2, 0.1, 0.3), IBVS)
    c = pid.update(-0.2, 9.0, 0.0)
    assert c.yaw_rate_rad_s < 0 and c.surge_m_s == 1.0
