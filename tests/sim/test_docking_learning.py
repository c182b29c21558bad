"""The SARSA(λ) learner, trained on the docking environment, gets better at its task.

The environment's boat turns with a steady bias (`yaw_bias` 0.2 of full demand: thrusters
that do not match), which the paper's diagonal H does not know: greedy, H alone
holds the target off centre. Judged on the environment's own reward, on 20 fixed
evaluation episodes run greedily (no exploration, no learning) before and after
training, so that exploration does not blur the comparison.
"""

import numpy as np

from companion.docking.sarsa import SarsaConfig, SarsaLambda
from sim.docking_env import DockingEnv
from sim.docking_training import Episode, run_episode, train

SEEDS = range(5)
EPISODES = 100


def evaluate(env: DockingEnv, learner: SarsaLambda) -> list[Episode]:
    return [run_episode(env, learner, 10**6 + k, learn=False) for k in range(20)]


def test_training_improves_the_greedy_policy_on_every_seed():
    before, after, rising = [], [], 0
    for seed in SEEDS:
        env = DockingEnv(yaw_bias=0.2)
        learner = SarsaLambda(SarsaConfig(), np.random.default_rng(seed))
        b = evaluate(env, learner)
        episodes = train(env, learner, EPISODES, seed=1000 * seed)
        first = np.mean([e.episode_return for e in episodes[:20]])
        last = np.mean([e.episode_return for e in episodes[-20:]])
        rising += last > first
        a = evaluate(env, learner)
        before.append(np.mean([e.episode_return for e in b]))
        after.append(np.mean([e.episode_return for e in a]))
        assert np.mean([e.contact for e in a]) >= 0.9
    print("greedy return before", np.round(before, 1), "after", np.round(after, 1))
    assert all(x > y for x, y in zip(after, before, strict=True))
    assert np.mean(after) > np.mean(before) + 200  # 10 more steps a run in the goal band
    # while learning, exploring: the last 20 episodes beat the first 20 on 18 of 20 seeds
    # (0..19, measured); here at least 4 of these 5
    print("seeds whose last 20 training episodes beat their first 20:", rising, "of 5")
    assert rising >= 4


def test_the_untrained_table_is_the_diagonal_controller():
    """H alone, greedy, docks (the paper's reason for H: reasonable control from the start)."""
    env = DockingEnv()
    learner = SarsaLambda(SarsaConfig(), np.random.default_rng(0))
    eps = evaluate(env, learner)
    assert np.mean([e.contact for e in eps]) == 1.0
