"""The IBVS law steers the docking environment's boat into contact: the sign conventions of
`companion.docking.ibvs` (Eq. 6-7, J_b) agree with the environment's own pinhole geometry."""

import math

import numpy as np
import pytest

from companion.docking.ibvs import IbvsGains, boat_servo, depth_m
from sim.docking_env import DEFAULT_CAMERA, DockingEnv

GAINS = IbvsGains(gain_1_s=1.0, standoff_m=0.6, heading_horizon_s=1.0, max_speed_m_s=1.0)


def nearest_action(env: DockingEnv, yaw_rate_rad_s: float) -> int:
    return int(np.argmin(np.abs(env.actions - yaw_rate_rad_s / env.r_max)))


@pytest.mark.parametrize("bearing_deg, current_m_s", [(20.0, 0.0), (-25.0, 0.1), (10.0, -0.15)])
def test_ibvs_steering_docks(bearing_deg: float, current_m_s: float):
    env = DockingEnv(delay_prob=0.3)
    obs, info0 = env.reset(seed=7, options={"bearing_deg": bearing_deg, "current_m_s": current_m_s,
                                           "partner_vel_m_s": (0.0, 0.0)})
    f_px = env.focal_px
    info0_px = info0["x_px"]
    errors = []
    for _ in range(env.max_steps):
        x = float(obs[0]) / f_px
        fwd, stbd = env.partner_from_lens_m()  # true range, standing in for vision's estimate
        cmd = boat_servo(x, 0.0, depth_m(math.hypot(fwd, stbd), x, 0.0), 0.0, GAINS,
                         DEFAULT_CAMERA)
        obs, _, terminated, truncated, info = env.step(nearest_action(env, cmd.yaw_rate_rad_s))
        errors.append(info["x_px"])
        if terminated or truncated:
            break
    assert info["contact"], info
    assert abs(info0_px) > 70.0  # it started well off the axis (10° is 81 px)
    lateral_m = env.partner_from_lens_m()[1]
    print(f"bearing {bearing_deg}°, current {current_m_s} m/s: {errors[-1]:.0f} px, "
          f"{lateral_m:.3f} m off the axis at contact")
    if current_m_s == 0.0:
        assert abs(errors[-1]) < 30.0  # centred at contact (30 px ≈ 3.8° at f = 457 px)
    # A proportional law leaves a cross current's error; the hull still meets the partner
    # within about a tenth of a metre of the bow's axis.
    assert abs(lateral_m) < 0.15  # measured 0.11 m in a 0.15 m/s cross current
