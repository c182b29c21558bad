"""The docking environment: gymnasium's API, and its geometry against the pinhole model by hand."""

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sim.docking_env import DockingEnv

F_PX = 320 / math.tan(math.radians(35))  # CAM_WIDTH 640, CAM_HFOV 70°
CALM = {"current_m_s": 0.0, "partner_vel_m_s": (0.0, 0.0)}


def test_passes_gymnasiums_checker():
    check_env(DockingEnv(noise_px=20.0), skip_render_check=True)


def test_start_pixel_is_the_projection_of_the_bearing():
    env = DockingEnv()
    obs, info = env.reset(seed=1, options={"bearing_deg": 10.0, **CALM})
    assert info["x_px"] == pytest.approx(F_PX * math.tan(math.radians(10.0)))
    assert obs[0] == pytest.approx(info["x_px"], abs=1e-3)
    assert env.reset(seed=1, options={"bearing_deg": -20.0, **CALM})[1]["x_px"] == \
        pytest.approx(-F_PX * math.tan(math.radians(20.0)))


def test_turning_to_starboard_moves_the_target_to_port():
    env = DockingEnv(delay_prob=0.0)
    env.reset(seed=0, options={"bearing_deg": 0.0, **CALM})
    xs = [env.step(49)[4]["x_px"] for _ in range(5)]
    assert all(b < a for a, b in zip([0.0, *xs[:-1]], xs, strict=True))


def test_straight_approach_makes_contact_at_the_predicted_time():
    # 4 m to 0.6 m from the lens at 0.5 m/s: 6.8 s; steering alternates the two
    # actions nearest zero (±1/49), so the heading stays within a few thousandths of a radian.
    env = DockingEnv(delay_prob=0.0, start_range_m=4.0, contact_m=0.6)
    env.reset(seed=0, options={"bearing_deg": 0.0, **CALM})
    t_s, k, rewards = 0.0, 0, []
    while True:
        _, r, terminated, truncated, info = env.step(24 + k % 2)
        t_s += info["dt_s"]
        rewards.append(r)
        k += 1
        if terminated or truncated:
            break
    assert terminated and info["contact"] and not info["lost"]
    assert t_s == pytest.approx(6.8, abs=0.06)
    assert set(rewards) == {50.0}  # on the axis all the way: the goal band every step


def test_losing_the_target_is_a_break():
    env = DockingEnv(delay_prob=0.0)
    env.reset(seed=0, options={"bearing_deg": 0.0, **CALM})
    for _ in range(200):
        _, r, terminated, truncated, info = env.step(0)  # hard to port
        if terminated:
            break
    assert terminated and info["lost"] and r == -5.0
    # lost while the ownship's heading put the partner beyond half the 70° field of view
    assert not truncated


def test_steps_last_fifty_ms_stretched_by_vision_delay():
    env = DockingEnv(delay_prob=0.3, surge_m_s=0.0, yaw_rate_max_rad_s=0.0, max_steps=10_000)
    env.reset(seed=4, options={"bearing_deg": 0.0, **CALM})
    dts = np.array([env.step(25)[4]["dt_s"] for _ in range(3000)])
    assert dts.min() == pytest.approx(0.05) and dts.max() <= 0.5
    stretched = dts > 0.05 + 1e-12
    assert stretched.mean() == pytest.approx(0.3, abs=0.03)
    assert dts[stretched].mean() == pytest.approx(0.275, abs=0.01)  # uniform on (0.05, 0.5)


def test_pixel_noise_and_truncation():
    env = DockingEnv(noise_px=20.0, delay_prob=0.0, surge_m_s=0.0, yaw_rate_max_rad_s=0.0,
                     max_steps=2000)
    obs, _ = env.reset(seed=2, options={"bearing_deg": 5.0, **CALM})
    truth = F_PX * math.tan(math.radians(5.0))
    seen = []
    for k in range(2000):
        obs, _, terminated, truncated, info = env.step(25)
        seen.append(obs[0] - truth)
        assert info["x_px"] == pytest.approx(truth)
        assert not terminated and truncated == (k == 1999)
    assert np.mean(seen) == pytest.approx(0.0, abs=1.5)
    assert np.std(seen) == pytest.approx(20.0, rel=0.05)


def test_same_seed_same_episode():
    def run(seed):
        env = DockingEnv(noise_px=5.0)
        out = [env.reset(seed=seed)[0][0]]
        out += [env.step(k % 50)[0][0] for k in range(40)]
        return out
    assert run(3) == run(3) and run(3) != run(4)


def test_refuses_a_bad_action():
    env = DockingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(50)
