"""The SARSA(λ) learner, trained on the docking environment, gets better at its task.

The environment's boat turns with a steady bias (`yaw_bias` 0.2 of full demand: thrusters
that do not match), which the paper's diagonal H does not know: greedy, H alone
holds the target off centre.

Judged on the environment's truth, not on the learner's reward: the share of steps in
which the true pixel error (`info["x_px"]`, before image noise) lies in the ±10 px goal
band, and contact, over 20 fixed evaluation episodes run greedily (no exploration, no
learning) before and after training. The training curve (on-policy, exploring) is
judged across seeds by a paired statistic rather than seed by seed: single seeds' first
and last 20 episodes differ by a noise as large as the gain (18 of seeds 0–19 rise,
measured), so "k of n seeds rise" passes or fails on one seed.
"""

import math

import numpy as np

from companion.docking.sarsa import SarsaConfig, SarsaLambda
from sim.docking_env import DockingEnv
from sim.docking_training import Episode, run_episode, train

SEEDS = range(8)
EPISODES = 100
EVAL = [10**6 + k for k in range(20)]
T_ONE_SIDED_5PCT_7DF = 1.895


def greedy_truth(env: DockingEnv, learner: SarsaLambda, seed: int) -> tuple[int, int, bool]:
    """(steps in the goal band by the true error, steps, contact) of one greedy episode."""
    obs, _ = env.reset(seed=seed)
    in_band = steps = 0
    while True:
        obs, _r, terminated, truncated, info = env.step(learner.greedy(
            learner.state(float(obs[0]))))
        steps += 1
        in_band += info["x_px"] is not None and abs(info["x_px"]) <= 10.0
        if terminated or truncated:
            return in_band, steps, bool(info["contact"])


def evaluate(env: DockingEnv, learner: SarsaLambda) -> list[Episode]:
    return [run_episode(env, learner, s, learn=False) for s in EVAL]


def test_training_improves_the_greedy_policy_on_every_seed():
    gains, rise = [], []
    for seed in SEEDS:
        env = DockingEnv(yaw_bias=0.2)
        learner = SarsaLambda(SarsaConfig(), np.random.default_rng(seed))
        before = [greedy_truth(env, learner, s) for s in EVAL]
        episodes = train(env, learner, EPISODES, seed=1000 * seed)
        after = [greedy_truth(env, learner, s) for s in EVAL]
        in_band_before = sum(b for b, _, _ in before)
        in_band_after = sum(b for b, _, _ in after)
        # seeds 0-19: 25 steps in the band before on every seed, 138-289 after (5.5-11.6x)
        assert in_band_after >= 3 * in_band_before, seed
        assert np.mean([c for _, _, c in after]) >= 0.9, seed  # 0.95-1.0 measured
        gains.append(in_band_after / in_band_before)
        rise.append(np.mean([e.episode_return for e in episodes[-20:]])
                    - np.mean([e.episode_return for e in episodes[:20]]))
    print("goal-band steps after / before, by seed:", np.round(gains, 1))
    # while learning, exploring: the last 20 training episodes against the first 20,
    # paired by seed. Seeds 0-7: t = 4.0 (mean +108); a one-sided 5 % test needs 1.895.
    t = np.mean(rise) / (np.std(rise, ddof=1) / math.sqrt(len(rise)))
    print("training return, last 20 - first 20 by seed:", np.round(rise, 1), "t =", round(t, 2))
    assert t >= T_ONE_SIDED_5PCT_7DF


def test_the_untrained_table_is_the_diagonal_controller():
    """H alone, greedy, docks (the paper's reason for H: reasonable control from the start)."""
    env = DockingEnv()
    learner = SarsaLambda(SarsaConfig(), np.random.default_rng(0))
    eps = evaluate(env, learner)
    assert np.mean([e.contact for e in eps]) == 1.0
