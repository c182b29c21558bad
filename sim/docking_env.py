"""A Gymnasium docking environment for the visual-servo learner (the paper's §4.4.2 task).

Data sheet
----------
Driven by: the true relative pose of two boats, projected through the camera's pinhole
model (`CameraConfig`: focal length from CAM_WIDTH/CAM_HFOV, lens CAM_POS_X ahead of
the hull's centre). Not the in-process `World` with the rendered camera and vision
pipeline: one vision step costs tens of milliseconds, and the learner needs thousands
of steps per test; this first version teaches and tests the learner in seconds. The
vision pipeline's effects it keeps are the ones the learner must cope with: pixel
noise, the non-deterministic vision delay, and losing the target out of the frame.

Observation: `Box(−W/2, W/2, (1,), float32)`, the horizontal pixel error u − c_x of
the partner's centre (positive: to starboard), plus Gaussian noise of `noise_px`.
Action: `Discrete(n_actions)`, index k of the normalised yaw demand
linspace(−1, 1, n_actions)[k] (positive turns to starboard). The surge is held at
`surge_m_s`: in the paper the learner steers, the range closes.
Boat model: the yaw rate follows the demand to first order, ṙ = (r_max (a + b) − r)/τ_r;
`yaw_bias` adds a steady turning demand (thrusters that do not match, a wind
moment weather-vaning the hull): the structure of its environment a learner must find;
the ownship is set sideways by a current `current_m_s` (drawn per episode), and the
partner drifts freely at a velocity drawn per episode.
Reward (Table 1, via `companion.docking.sarsa.reward`): 50 when the error is within
the goal band, −5 when the target is lost (a break), −|error|/200 px otherwise.
Termination: contact (the partner within `contact_m` of the lens) or a break (the
partner outside the horizontal field of view or behind). Truncation: `max_steps`.
Timing: each step lasts the 50 ms base sampling period stretched by the vision
delay: with probability `delay_prob` a step waits for a vision result, uniform up to
a total of 500 ms (Table 1's note). `info["dt_s"]` carries the step's length.
Start: partner at `start_range_m` (4 m) from the lens, its bearing uniform within
±`start_bearing_deg`, its drift velocity (north, east) normal with deviation
`partner_drift_m_s` per axis, the cross current uniform within ±`current_m_s`; reset's
`options` may fix any of them: `bearing_deg`, `partner_vel_m_s`, `current_m_s`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from companion.camera import CameraConfig
from companion.docking.sarsa import SarsaConfig, reward
from companion.vision.bearing import focal_px

DEFAULT_CAMERA = CameraConfig(640, 480, 70.0, 10.0, 0.5, 0.3, 2.0)
DEFAULT_SARSA = SarsaConfig()


class DockingEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, camera: CameraConfig = DEFAULT_CAMERA,
                 sarsa: SarsaConfig = DEFAULT_SARSA, surge_m_s: float = 0.5,
                 yaw_rate_max_rad_s: float = 1.2, yaw_tau_s: float = 0.3,
                 current_m_s: float = 0.15, partner_drift_m_s: float = 0.05,
                 noise_px: float = 0.0, base_dt_s: float = 0.05, max_dt_s: float = 0.5,
                 delay_prob: float = 0.3, start_range_m: float = 4.0,
                 start_bearing_deg: float = 25.0, contact_m: float = 0.6,
                 max_steps: int = 600, yaw_bias: float = 0.0) -> None:
        self.camera = camera
        self.sarsa = sarsa
        self.surge_m_s = surge_m_s
        self.r_max = yaw_rate_max_rad_s
        self.tau_r = yaw_tau_s
        self.current_m_s = current_m_s
        self.drift_m_s = partner_drift_m_s
        self.noise_px = noise_px
        self.base_dt_s = base_dt_s
        self.max_dt_s = max_dt_s
        self.delay_prob = delay_prob
        self.start_range_m = start_range_m
        self.start_bearing_rad = math.radians(start_bearing_deg)
        self.contact_m = contact_m
        self.max_steps = max_steps
        self.yaw_bias = yaw_bias
        self.focal_px = focal_px(camera)
        half_w = camera.width_px / 2
        self.observation_space = spaces.Box(-half_w, half_w, (1,), np.float32)
        self.action_space = spaces.Discrete(sarsa.n_actions)
        self.actions = np.linspace(-sarsa.a_max, sarsa.a_max, sarsa.n_actions)
        self._pose = np.zeros(3)  # ownship (north, east, heading ψ), world frame
        self._r = 0.0
        self._partner = np.zeros(2)
        self._partner_vel = np.zeros(2)
        self._current = np.zeros(2)
        self._steps = 0

    def partner_from_lens_m(self) -> tuple[float, float]:
        """Ground truth: (forward, starboard) of the partner from the lens, m."""
        n, e, psi = self._pose
        lens = np.array([n, e]) + self.camera.mount_forward_m * np.array([math.cos(psi),
                                                                           math.sin(psi)])
        d = self._partner - lens
        return (d[0] * math.cos(psi) + d[1] * math.sin(psi),
                -d[0] * math.sin(psi) + d[1] * math.cos(psi))

    def _pixel_error(self) -> float | None:
        """u − c_x of the partner, None when it is not in the frame."""
        fwd, stbd = self.partner_from_lens_m()
        if fwd <= 0:
            return None
        x_px = self.focal_px * stbd / fwd
        return x_px if abs(x_px) <= self.camera.width_px / 2 else None

    def _observe(self, x_px: float | None) -> np.ndarray:
        half_w = self.camera.width_px / 2
        if x_px is None:
            return np.array([0.0], dtype=np.float32)
        noisy = x_px + (self.np_random.normal(0.0, self.noise_px) if self.noise_px else 0.0)
        return np.array([np.clip(noisy, -half_w, half_w)], dtype=np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        self._pose = np.zeros(3)
        self._r = 0.0
        lens_fwd = self.camera.mount_forward_m
        options = options or {}
        bearing = (math.radians(options["bearing_deg"]) if "bearing_deg" in options
                   else rng.uniform(-self.start_bearing_rad, self.start_bearing_rad))
        self._partner = np.array([lens_fwd + self.start_range_m * math.cos(bearing),
                                  self.start_range_m * math.sin(bearing)])
        self._partner_vel = np.array(options.get("partner_vel_m_s",
                                                 rng.normal(0.0, self.drift_m_s, 2)), float)
        self._current = np.array([0.0, options.get(
            "current_m_s", rng.uniform(-self.current_m_s, self.current_m_s))])
        self._steps = 0
        x_px = self._pixel_error()
        return self._observe(x_px), {"x_px": x_px, "dt_s": 0.0}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        demand = float(self.actions[int(action)])
        dt_s = self.base_dt_s
        if self.np_random.random() < self.delay_prob:
            dt_s = self.np_random.uniform(self.base_dt_s, self.max_dt_s)
        n_sub = max(1, math.ceil(dt_s / 0.01))
        h = dt_s / n_sub
        for _ in range(n_sub):
            self._r += (self.r_max * (demand + self.yaw_bias) - self._r) / self.tau_r * h
            psi = self._pose[2]
            vel = self.surge_m_s * np.array([math.cos(psi), math.sin(psi)]) + self._current
            self._pose[:2] += vel * h
            self._pose[2] = psi + self._r * h
            self._partner += self._partner_vel * h
        self._steps += 1
        x_px = self._pixel_error()
        fwd, stbd = self.partner_from_lens_m()
        contact = x_px is not None and math.hypot(fwd, stbd) <= self.contact_m
        r = reward(x_px, self.sarsa)
        terminated = x_px is None or contact
        truncated = not terminated and self._steps >= self.max_steps
        info = {"x_px": x_px, "dt_s": dt_s, "contact": contact, "lost": x_px is None}
        return self._observe(x_px), r, terminated, truncated, info
