"""The IBVS law of Eq. 6-7 and its reduction to a two-thruster boat, against hand calculations."""

import math

import numpy as np
import pytest

from companion.camera import CameraConfig
from companion.docking.ibvs import (
    IbvsGains,
    ServoCommand,
    boat_servo,
    body_to_camera,
    camera_twist,
    depth_m,
    heading_speed_setpoint,
    interaction_matrix,
    normalised,
    servo_from_pixels,
)

LEVEL = CameraConfig(640, 480, 90.0, 10.0, 0.5, 0.3, 0.0)  # f = 320 px (HFOV 90°)


def test_jacobian_on_the_optical_axis():
    # x = y = 0, Z = 2: only the 1/Z and the rotation terms remain.
    np.testing.assert_allclose(interaction_matrix(0.0, 0.0, 2.0),
                               [[-0.5, 0, 0, 0, -1, 0], [0, -0.5, 0, 1, 0, 0]])


def test_jacobian_off_axis_entries():
    # x = 0.2, y = −0.1, Z = 4, each entry of Eq. 6 by hand:
    # row 1: −1/4, 0, 0.2/4, 0.2·(−0.1), −(1 + 0.04), −0.1
    # row 2: 0, −1/4, −0.1/4, 1 + 0.01, −0.2·(−0.1), −0.2
    np.testing.assert_allclose(interaction_matrix(0.2, -0.1, 4.0),
                               [[-0.25, 0, 0.05, -0.02, -1.04, -0.1],
                                [0, -0.25, -0.025, 1.01, 0.02, -0.2]])


def test_pseudo_inverse_is_a_right_inverse():
    L = interaction_matrix(0.3, 0.2, 1.5)
    np.testing.assert_allclose(L @ np.linalg.pinv(L), np.eye(2), atol=1e-12)


def test_eq7_on_axis_turns_and_slides_towards_the_target():
    # On the axis at Z = 2, L Lᵀ = 1.25 I, so L⁺ e = Lᵀ e / 1.25; e = (0.1, 0):
    # Lᵀ e = (−0.05, 0, 0, 0, −0.1, 0); v = −λ L⁺ e = (0.04, 0, 0, 0, 0.08, 0) for λ = 1.
    v = camera_twist(interaction_matrix(0.0, 0.0, 2.0), np.array([0.1, 0.0]), 1.0)
    np.testing.assert_allclose(v, [0.04, 0, 0, 0, 0.08, 0], atol=1e-12)
    # and the error then decays at the rate λ: ė = L v = −λ e
    np.testing.assert_allclose(interaction_matrix(0.0, 0.0, 2.0) @ v, [-0.1, 0.0], atol=1e-12)


def test_depth_from_range():
    assert depth_m(4.0, 0.0, 0.0) == 4.0
    assert depth_m(5.0, 0.75, 0.0) == pytest.approx(4.0)  # ray length √(1 + 0.5625) = 1.25


def test_normalised_coordinates():
    assert normalised(320, 240, LEVEL) == (0.0, 0.0)
    assert normalised(480, 80, LEVEL) == pytest.approx((0.5, -0.5))  # f = 320 px


def test_body_twist_of_a_tilted_camera():
    # Tilted 30° down: surge 1 m/s is (0, −sin 30°, cos 30°) in the camera's (x, y, z);
    # yaw rate 1 rad/s turns about the body's down axis, (0, cos 30°, sin 30°), and swings
    # the lens 0.5 m ahead sideways at 0.5 m/s.
    cam = CameraConfig(640, 480, 90.0, 10.0, 0.5, 0.3, 30.0)
    J = body_to_camera(cam)
    np.testing.assert_allclose(J @ [1, 0], [0, -0.5, math.sqrt(3) / 2, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(J @ [0, 1], [0.5, 0, 0, 0, math.sqrt(3) / 2, 0.5], atol=1e-12)


GAINS = IbvsGains(gain_1_s=0.5, standoff_m=1.0, heading_horizon_s=1.0, max_speed_m_s=3.0)


def test_boat_servo_on_axis_closes_the_range_only():
    # On the axis [ẋ, Ż] = [[0, −(a/Z + 1)], [−1, 0]] [u, r]: u = λ (Z − Z_d), r = 0.
    cmd = boat_servo(0.0, 0.0, 4.0, 0.0, GAINS, LEVEL)
    assert cmd.surge_m_s == pytest.approx(0.5 * 3.0)
    assert cmd.yaw_rate_rad_s == pytest.approx(0.0, abs=1e-12)


def test_boat_servo_off_axis_by_hand():
    # x = 0.1, y = 0, Z = 4, a = 0.5, level: ẋ = 0.025 u − 1.135 r, Ż = −u + 0.4 r.
    # M = [[0.025, −1.135], [−1, 0.4]], det = −1.125, M⁻¹ e for e = (0.1, 3):
    # (0.4·0.1 + 1.135·3, 0.1 + 0.025·3) / −1.125 = (−3.06222, −0.155556);
    # [u, r] = −0.5 M⁻¹ e = (1.53111, 0.0777778).
    cmd = boat_servo(0.1, 0.0, 4.0, 0.0, GAINS, LEVEL)
    assert cmd.surge_m_s == pytest.approx(1.531111, rel=1e-5)
    assert cmd.yaw_rate_rad_s == pytest.approx(0.0777778, rel=1e-5)


def test_speed_is_limited():
    slow = IbvsGains(0.5, 1.0, 1.0, 0.4)
    assert boat_servo(0.0, 0.0, 10.0, 0.0, slow, LEVEL).surge_m_s == 0.4


def test_heading_setpoint_leads_by_the_horizon_and_wraps():
    sp = heading_speed_setpoint(ServoCommand(0.7, 0.2), math.pi - 0.1, IbvsGains(0.5, 1, 2.0, 3))
    assert sp.heading_rad == pytest.approx(-math.pi + 0.3)
    assert sp.surge_m_s == 0.7


def test_target_to_starboard_steers_to_starboard():
    sp = servo_from_pixels(480, 260, 3.0, 0.0, GAINS, LEVEL)
    assert sp.heading_rad > 0 and sp.surge_m_s > 0
    sp = servo_from_pixels(160, 260, 3.0, 0.0, GAINS, LEVEL)
    assert sp.heading_rad < 0
