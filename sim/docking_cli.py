"""`corral dock`: train the docking learner on its environment, and reset what it learned.

    corral dock train --q Q.txt [--episodes N] [--seed S] [--yaw-bias B] [--noise-px σ]
    corral dock reset --q Q.txt

`train` continues from the stored Q table (the paper's trials improve over time, so
learning carries over between runs and sessions), saves it atomically at the end, and
prints the greedy return on 20 fixed evaluation episodes before and after, with the
mean training return of the first and last tenth of the episodes. `reset` replaces the
table by the initial H (the old one is kept as `<name>.bak`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from companion.docking.sarsa import SarsaConfig, SarsaLambda, load_table, reset_table, save_table
from sim.docking_env import DockingEnv
from sim.docking_training import run_episode, train

EVAL_EPISODES = 20
EVAL_SEED = 10**6


def greedy_return(env: DockingEnv, learner: SarsaLambda) -> float:
    return float(np.mean([run_episode(env, learner, EVAL_SEED + k, learn=False).episode_return
                          for k in range(EVAL_EPISODES)]))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="corral dock", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="action", required=True)
    tr = sub.add_parser("train", help="train on the docking environment, continuing the table")
    tr.add_argument("--q", type=Path, required=True, help="the Q-table file")
    tr.add_argument("--episodes", type=int, default=100)
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--yaw-bias", type=float, default=0.0,
                    help="steady turning demand of the simulated boat (mismatched thrusters)")
    tr.add_argument("--noise-px", type=float, default=0.0, help="image noise σ, pixels")
    rs = sub.add_parser("reset", help="forget what was learned: the table becomes H")
    rs.add_argument("--q", type=Path, required=True)
    args = parser.parse_args(argv)
    cfg = SarsaConfig()
    if args.action == "reset":
        reset_table(args.q, cfg)
        print(f"{args.q}: reset to the initial table H")
        return 0
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    q, notices = load_table(args.q, cfg)
    for n in notices:
        print(n.text)
    env = DockingEnv(yaw_bias=args.yaw_bias, noise_px=args.noise_px)
    learner = SarsaLambda(cfg, np.random.default_rng(args.seed), q)
    before = greedy_return(env, learner)
    episodes = train(env, learner, args.episodes, args.seed * 100_003)
    after = greedy_return(env, learner)
    save_table(args.q, learner.q)
    tenth = max(1, args.episodes // 10)
    first = np.mean([e.episode_return for e in episodes[:tenth]])
    last = np.mean([e.episode_return for e in episodes[-tenth:]])
    contact = np.mean([e.contact for e in episodes])
    print(f"greedy return {before:.1f} -> {after:.1f}; training return first {tenth} "
          f"{first:.1f}, last {tenth} {last:.1f}; contact {contact:.0%}; saved {args.q}")
    return 0
