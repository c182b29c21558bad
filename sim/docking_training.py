"""Train the SARSA(λ) learner on the docking environment, one episode at a time.

The loop is Algorithm 1's outer two: the environment's observation is binned into a
state, the learner acts, the environment rewards, the learner updates. Nothing in it
knows about boats beyond the `DockingEnv` interface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.docking.sarsa import SarsaLambda
from sim.docking_env import DockingEnv


@dataclass(frozen=True)
class Episode:
    episode_return: float
    steps: int
    duration_s: float
    contact: bool
    lost: bool
    rms_error_px: float


def run_episode(env: DockingEnv, learner: SarsaLambda, seed: int | None = None,
                learn: bool = True) -> Episode:
    obs, _ = env.reset(seed=seed)
    s = learner.state(float(obs[0]))
    a = learner.begin_episode(s) if learn else learner.greedy(s)
    total, t_s, errors, info = 0.0, 0.0, [], {}
    steps = 0
    while True:
        obs, r, terminated, truncated, info = env.step(a)
        steps += 1
        total += r
        t_s += info["dt_s"]
        if info["x_px"] is not None:
            errors.append(info["x_px"])
        s_next = None if terminated else learner.state(float(obs[0]))
        if learn:
            a_next = learner.update(s, a, r, s_next)
        else:
            a_next = None if s_next is None else learner.greedy(s_next)
        if terminated or truncated:
            break
        s, a = s_next, a_next
    rms = float(np.sqrt(np.mean(np.square(errors)))) if errors else float("nan")
    return Episode(total, steps, t_s, bool(info.get("contact")), bool(info.get("lost")), rms)


def train(env: DockingEnv, learner: SarsaLambda, episodes: int, seed: int) -> list[Episode]:
    """`episodes` learning episodes, episode k reset with seed `seed + k`."""
    return [run_episode(env, learner, seed + k) for k in range(episodes)]
