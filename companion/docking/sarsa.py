"""SARSA(λ) with exploration guidance (the paper's Algorithm 1, Table 1): a learner that knows
nothing about boats.

It sees a scalar x (the paper: the target's horizontal pixel error), binned into
`DOCK_RL_NSTATE` states over [−X, X], and picks one of `DOCK_RL_NACTION` actions
spaced evenly over [−A, A]. The paper's grids, −200:8:200 and −1:0.04:1, hold 51
values each while the text says 50; we keep 50, as the text and the 50 × 50 H say:
states are 50 bins of 8 px (edges −200, −192, …, 200, a value outside clips to the
end bin) and actions the 50 values linspace(−1, 1, 50).

Algorithm 1, with Sutton and Barto's (1998) accumulating traces:

    a* = argmax_a Q(s′, a)
    a′ = a* with probability 1 − ε, else uniform over |a′ − a*| ≤ σ_e  (guided exploration)
    δ = r + γ Q(s′, a′) − Q(s, a)          (δ = r − Q(s, a) when s′ is terminal)
    e(s, a) ← e(s, a) + 1
    Q ← Q + α δ e;   e ← γ λ e

σ_e = 20 and σ_h = 5 are in action indices. An action is a value in [−1, 1], so a
bound of 20 on its value would bound nothing; the paper builds H over indices ("the
peak in column i falls in the i-th position"), and "a measure of difference between
actions" on a grid is the index distance. σ_e = 20 of 50 indices bounds exploration
to ±0.82 of the action range around the greedy one.

H, the initial Q: for state i a Gaussian probability density over the action
indices, peak at index i, deviation σ_h (the paper: "a Gaussian probability
distribution ... shifted so that the peak in column i falls in the ith position"),
times `DOCK_RL_H_GAIN` (1: the density itself, the paper's reading). Scales of 100 and
1000 were tried on `DockingEnv`; they did not change which way learning went.

The error of Table 1's "−error" is normalised by X (see `reward`): Table 1 does not say
in which units it is, and in pixels it makes losing the target the cheapest outcome.

Table 1 leaves α, γ, λ and ε unstated; the defaults here are Sutton and Barto's
usual values. Traces are cleared at each episode's start (Algorithm 1 clears them
once; between episodes a stale trace would credit the last episode with this one's
reward). Ties in the argmax go to the lowest index, so the learner is deterministic
for a given generator.

The Q table persists as a text file, written atomically by `params.atomic`: a header
line with the shape, then one line of Q values per state. A bad file is refused with
its line named, set aside, and the backup is loaded.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from params import ParamDef, ParamStore, ParamType
from params.atomic import Notice, load_state, notice, write_state

log = logging.getLogger("corral.docking.sarsa")

PARAMS = (
    ParamDef("DOCK_RL_NSTATE", ParamType.INT32, 50, 2, 1000, "",
             "SARSA(λ): number of states over the pixel error range (paper Table 1)."),
    ParamDef("DOCK_RL_XMAX", ParamType.REAL32, 200.0, 1.0, 2000.0, "",
             "SARSA(λ): states span ± this pixel error (pixels)."),
    ParamDef("DOCK_RL_NACTION", ParamType.INT32, 50, 2, 1000, "",
             "SARSA(λ): number of actions over ± DOCK_RL_AMAX."),
    ParamDef("DOCK_RL_AMAX", ParamType.REAL32, 1.0, 0.01, 1.0, "",
             "SARSA(λ): largest action (normalised yaw demand)."),
    ParamDef("DOCK_RL_GOAL", ParamType.REAL32, 10.0, 0.0, 500.0, "",
             "SARSA(λ): goal band, ± this pixel error (pixels)."),
    ParamDef("DOCK_RL_R_GOAL", ParamType.REAL32, 50.0, -1000.0, 1000.0, "",
             "SARSA(λ): reward of a step that ends in the goal band."),
    ParamDef("DOCK_RL_R_BREAK", ParamType.REAL32, -5.0, -1000.0, 1000.0, "",
             "SARSA(λ): reward when the target is lost (a break)."),
    ParamDef("DOCK_RL_R_ERR", ParamType.REAL32, 1.0, 0.0, 100.0, "",
             "SARSA(λ): reward −(this × |error| / DOCK_RL_XMAX) outside the goal band."),
    ParamDef("DOCK_RL_ALPHA", ParamType.REAL32, 0.1, 0.0, 1.0, "",
             "SARSA(λ): learning rate α (not in the paper)."),
    ParamDef("DOCK_RL_GAMMA", ParamType.REAL32, 0.9, 0.0, 1.0, "",
             "SARSA(λ): discount γ (not in the paper)."),
    ParamDef("DOCK_RL_LAMBDA", ParamType.REAL32, 0.8, 0.0, 1.0, "",
             "SARSA(λ): eligibility trace decay λ (not in the paper)."),
    ParamDef("DOCK_RL_EPS", ParamType.REAL32, 0.1, 0.0, 1.0, "",
             "SARSA(λ): exploration probability ε (not in the paper)."),
    ParamDef("DOCK_RL_SIG_E", ParamType.INT32, 20, 0, 1000, "",
             "SARSA(λ): exploration guidance σ_e, in action indices (paper: 20)."),
    ParamDef("DOCK_RL_SIG_H", ParamType.REAL32, 5.0, 0.1, 1000.0, "",
             "SARSA(λ): deviation σ_h of the Gaussian-diagonal initial Q table, in indices."),
    ParamDef("DOCK_RL_H_GAIN", ParamType.REAL32, 1.0, 0.0, 1.0e6, "",
             "SARSA(λ): scale of the initial Q table H (1: a probability density, the paper)."),
)

FILE_MAGIC = "# corral sarsa q-table v1"


class QTableError(ValueError):
    """A Q-table file that cannot be loaded; the message names the file and line."""


@dataclass(frozen=True)
class SarsaConfig:
    n_states: int = 50
    x_max: float = 200.0
    n_actions: int = 50
    a_max: float = 1.0
    goal_band: float = 10.0
    reward_goal: float = 50.0
    reward_break: float = -5.0
    reward_per_error: float = 1.0
    alpha: float = 0.1
    gamma: float = 0.9
    lam: float = 0.8
    epsilon: float = 0.1
    sigma_e: int = 20
    sigma_h: float = 5.0
    h_gain: float = 1.0

    @staticmethod
    def from_params(p: ParamStore) -> SarsaConfig:
        g = p.get
        return SarsaConfig(int(g("DOCK_RL_NSTATE")), g("DOCK_RL_XMAX"), int(g("DOCK_RL_NACTION")),
                           g("DOCK_RL_AMAX"), g("DOCK_RL_GOAL"), g("DOCK_RL_R_GOAL"),
                           g("DOCK_RL_R_BREAK"), g("DOCK_RL_R_ERR"), g("DOCK_RL_ALPHA"),
                           g("DOCK_RL_GAMMA"), g("DOCK_RL_LAMBDA"), g("DOCK_RL_EPS"),
                           int(g("DOCK_RL_SIG_E")), g("DOCK_RL_SIG_H"), g("DOCK_RL_H_GAIN"))


def reward(error: float | None, cfg: SarsaConfig) -> float:
    """Table 1: 50 in the goal band, −5 on a break (`error` None), −error otherwise.

    The error is normalised by the state range X (so −1 at the edge of the states): in
    pixels, a break (−5) would cost less than one step 6 px outside the goal band, and
    the learner learns to throw the target out of the frame. Measured on `DockingEnv`
    with the error in pixels: over 100 episodes contact fell from 97 % of the first 20
    to 0 % of the last 20, on each of 5 seeds.
    """
    if error is None:
        return cfg.reward_break
    if abs(error) <= cfg.goal_band:
        return cfg.reward_goal
    return -cfg.reward_per_error * abs(error) / cfg.x_max


def initial_table(cfg: SarsaConfig) -> np.ndarray:
    """H: row s is a Gaussian density over action indices, peak at the aligned index."""
    s = np.arange(cfg.n_states)[:, None]
    a = np.arange(cfg.n_actions)[None, :]
    peak = s * (cfg.n_actions - 1) / max(cfg.n_states - 1, 1)  # index i ↔ index i when square
    return cfg.h_gain * (np.exp(-0.5 * ((a - peak) / cfg.sigma_h) ** 2)
            / (cfg.sigma_h * math.sqrt(2 * math.pi)))


class SarsaLambda:
    """Tabular SARSA(λ) over Q[state, action]; the caller gives x and the reward."""

    def __init__(self, cfg: SarsaConfig, rng: np.random.Generator,
                 q: np.ndarray | None = None) -> None:
        self.cfg = cfg
        self.rng = rng
        self.actions = np.linspace(-cfg.a_max, cfg.a_max, cfg.n_actions)
        self.q = initial_table(cfg) if q is None else np.array(q, dtype=float)
        if self.q.shape != (cfg.n_states, cfg.n_actions):
            raise ValueError(f"Q table is {self.q.shape}, config wants "
                             f"{(cfg.n_states, cfg.n_actions)}")
        self.e = np.zeros_like(self.q)

    def state(self, x: float) -> int:
        """The bin of x: n equal bins over [−X, X], values outside in the end bins."""
        c = self.cfg
        i = math.floor((x + c.x_max) / (2 * c.x_max) * c.n_states)
        return min(max(i, 0), c.n_states - 1)

    def greedy(self, s: int) -> int:
        return int(np.argmax(self.q[s]))

    def select(self, s: int) -> int:
        """ε-greedy with exploration guidance: explore only within σ_e indices of a*."""
        best = self.greedy(s)
        if self.rng.random() < self.cfg.epsilon:
            lo = max(0, best - self.cfg.sigma_e)
            hi = min(self.cfg.n_actions - 1, best + self.cfg.sigma_e)
            return int(self.rng.integers(lo, hi + 1))
        return best

    def begin_episode(self, s: int) -> int:
        """Clear the traces; the first action in `s`."""
        self.e[:] = 0.0
        return self.select(s)

    def update(self, s: int, a: int, r: float, s_next: int | None) -> int | None:
        """One step of Algorithm 1; `s_next` None is a terminal state. Returns a′."""
        c = self.cfg
        if s_next is None:
            a_next = None
            delta = r - self.q[s, a]
        else:
            a_next = self.select(s_next)
            delta = r + c.gamma * self.q[s_next, a_next] - self.q[s, a]
        self.e[s, a] += 1.0
        self.q += c.alpha * delta * self.e
        self.e *= c.gamma * c.lam
        return a_next


def format_table(q: np.ndarray) -> bytes:
    lines = [f"{FILE_MAGIC} states={q.shape[0]} actions={q.shape[1]}"]
    lines += [" ".join(repr(float(v)) for v in row) for row in q]
    return ("\n".join(lines) + "\n").encode()


def parse_table(path: Path, data: bytes) -> np.ndarray:
    """The table in `data`, or `QTableError` naming `path:line`."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise QTableError(f"{path}:1: not UTF-8 text ({e.reason})") from None
    lines = text.splitlines()
    head = lines[0].split() if lines else []
    magic = FILE_MAGIC.split()
    if head[:len(magic)] != magic or len(head) != len(magic) + 2:
        raise QTableError(f"{path}:1: not a Q table: expected '{FILE_MAGIC} states=N actions=M'")
    try:
        fields = dict(f.split("=", 1) for f in head[len(magic):])
        n_s, n_a = int(fields["states"]), int(fields["actions"])
    except (ValueError, KeyError):
        raise QTableError(f"{path}:1: bad shape in header {lines[0]!r}") from None
    if len(lines) - 1 != n_s:
        raise QTableError(f"{path}:{len(lines) + 1}: {len(lines) - 1} rows, header says {n_s}")
    q = np.empty((n_s, n_a))
    for i, line in enumerate(lines[1:]):
        cells = line.split()
        if len(cells) != n_a:
            raise QTableError(f"{path}:{i + 2}: {len(cells)} values, header says {n_a}")
        try:
            q[i] = [float(c) for c in cells]
        except ValueError as e:
            raise QTableError(f"{path}:{i + 2}: {e}") from None
        if not np.all(np.isfinite(q[i])):
            raise QTableError(f"{path}:{i + 2}: not a finite number")
    return q


def save_table(path: Path, q: np.ndarray) -> None:
    """Write atomically; the previous table becomes `<name>.bak`. Raises `StateWriteError`."""
    write_state(path, format_table(q))


def load_table(path: Path, cfg: SarsaConfig) -> tuple[np.ndarray, list[Notice]]:
    """The stored table, or H when there is none or it does not fit `cfg` (with a notice)."""
    q, notices = load_state(path, parse_table, QTableError)
    if q is None:
        return initial_table(cfg), notices
    if q.shape != (cfg.n_states, cfg.n_actions):
        notices.append(notice(logging.WARNING,
                              f"{path}: Q table is {q.shape[0]}×{q.shape[1]}, the parameters ask "
                              f"for {cfg.n_states}×{cfg.n_actions}: starting from H",
                              f"{path.name}: shape changed, reset"))
        return initial_table(cfg), notices
    return q, notices


def reset_table(path: Path, cfg: SarsaConfig) -> None:
    """Forget what was learned: the stored table becomes H (the old one stays as `.bak`)."""
    save_table(path, initial_table(cfg))
