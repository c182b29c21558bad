"""SARSA(λ) as the visual servo of loop A (DOCK_LAW 2), learning on line during real docks.

The learner (`sarsa.SarsaLambda`, Algorithm 1) steers; the boat around it:

* **State** is the horizontal centroid error u − c_x in pixels (Table 1's x), one step
  of Algorithm 1 per fresh vision report: the 50 ms base sampling of the servo loop,
  stretched to the vision's own period whenever no new report has come (Table 1's
  note), so an action is held until the camera says what it did.
* **Action** a ∈ [−1, 1] is a yaw-rate demand, r = a · DOCK_RL_RATE, turned into the
  cascade's heading setpoint as for IBVS and PID (ψ_d = ψ + r T_h). The paper's actions
  are "the power of two thrusters ... the heading": the cascade keeps its inner loop,
  so the learner asks for a turn rather than for raw thrust. With DOCK_RL_RATE =
  0.66 rad/s the diagonal H is PID's proportional term (K_p = 1.5 per unit of
  tan bearing; 200 px is 0.44 of it at f = 457 px): the learner starts where the
  baseline is and learns only what that misses.
* **Speed** is not learned: it is the IBVS depth law's, u = λ (Z − Z_d) clipped to
  DOCK_SPD_MAX, the same as the PID baseline's, so that SARSA and PID differ only in how
  they steer and the comparison isolates the learner (the paper's SARSA acts on the
  horizontal error alone, Table 1). Learning the speed too would square the table for a
  quantity the depth law already controls without error.
* **Episodes** are sightings: a dock's first fresh report begins one (traces cleared);
  contact ends it as a terminal step rewarded by the last error; losing the target
  (loop A handing back to B) ends it with the break reward −5, and a re-acquisition
  begins the next.
* **Learning on line** while DOCK_RL_LEARN is 1: ε-greedy with guidance, updates every
  step, and the table written atomically at the end of each dock (`DockLearning.save`),
  so the next dock, and the next session, start from it. At 0 the table is frozen:
  greedy actions, no updates, nothing written.

Where the table lives: `dock_q.txt` in the boat's state directory (beside
`params.parm`), the table being what this boat has learned of its own hull and water;
in memory only when the boat has no state directory (a SITL run without one), where
it still carries over from dock to dock of the process.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from companion.docking.ibvs import IbvsGains, ServoCommand
from companion.docking.sarsa import (
    SarsaConfig,
    SarsaLambda,
    initial_table,
    load_table,
    reward,
    save_table,
)
from params import ParamDef, ParamStore, ParamType
from params.atomic import StateWriteError

log = logging.getLogger("corral.docking.sarsa")

PARAMS = (
    ParamDef("DOCK_RL_RATE", ParamType.REAL32, 0.66, 0.01, 5.0, "rad/s",
             "SARSA(λ) servo: yaw rate asked for by the action ±1 (0.66: H is PID's P term)."),
    ParamDef("DOCK_RL_LEARN", ParamType.INT32, 1, 0, 1, "",
             "SARSA(λ) servo: learn on line during docks and keep the table (1), or fly the "
             "stored table frozen (0).", values=((0, "Frozen"), (1, "Learn"))),
)

Q_FILE = "dock_q.txt"


class DockLearning:
    """What the boat has learned, between docks: the table, its file, the explorer's rng."""

    def __init__(self, path: Path | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.path = path
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.table: np.ndarray | None = None
        """The table in memory (None: not loaded yet, `load` reads the file or makes H)."""

    def load(self, cfg: SarsaConfig) -> np.ndarray:
        if self.table is not None and self.table.shape == (cfg.n_states, cfg.n_actions):
            return self.table
        if self.path is None:
            self.table = initial_table(cfg)
            return self.table
        self.table, _notices = load_table(self.path, cfg)  # each notice is logged as made
        return self.table

    def save(self, q: np.ndarray) -> None:
        """Keep `q`; write it atomically when there is a file. A failed write is logged and
        the table stays in memory: the dock has ended either way."""
        self.table = np.array(q)
        if self.path is None:
            return
        try:
            save_table(self.path, self.table)
        except StateWriteError as e:
            log.error("docking: Q table not saved: %s", e)


class SarsaServo:
    """Loop A's steering by SARSA(λ); one per dock."""

    def __init__(self, params: ParamStore, ibvs: IbvsGains, store: DockLearning) -> None:
        self.cfg = SarsaConfig.from_params(params)
        self.learn = bool(params.get("DOCK_RL_LEARN"))
        self.rate_rad_s = params.get("DOCK_RL_RATE")
        self.ibvs = ibvs
        self.store = store
        self.learner = SarsaLambda(self.cfg, store.rng, store.load(self.cfg))
        self._s: int | None = None  # state and action of the step under way
        self._a: int | None = None
        self._error_px: float | None = None
        self._capture_s: float | None = None
        self.q_trace: list[tuple[float, float]] = []
        """(capture time, Q(s, a) of the action taken): the paper's Fig. 12."""
        self.steps = 0

    def _choose(self, s: int) -> int:
        return self.learner.select(s) if self.learn else self.learner.greedy(s)

    def update(self, error_px: float, z_m: float, capture_s: float) -> ServoCommand:
        """The command for a report of horizontal error `error_px` at depth `z_m`."""
        if self._capture_s is None or capture_s > self._capture_s:
            s = self.learner.state(error_px)
            if self._s is None or self._a is None:
                a = self.learner.begin_episode(s) if self.learn else self.learner.greedy(s)
            elif self.learn:
                a = self.learner.update(self._s, self._a, reward(error_px, self.cfg), s)
                assert a is not None
            else:
                a = self.learner.greedy(s)
            self._s, self._a = s, a
            self._error_px, self._capture_s = error_px, capture_s
            self.q_trace.append((capture_s, float(self.learner.q[s, a])))
            self.steps += 1
        assert self._a is not None
        r = float(self.learner.actions[self._a]) * self.rate_rad_s
        u = self.ibvs.gain_1_s * (z_m - self.ibvs.standoff_m)
        return ServoCommand(max(-self.ibvs.max_speed_m_s, min(self.ibvs.max_speed_m_s, u)), r)

    def lost(self) -> None:
        """The target is lost (loop A handed back to B): a break, the episode ends."""
        if self.learn and self._s is not None and self._a is not None:
            self.learner.update(self._s, self._a, self.cfg.reward_break, None)
        self._s = self._a = None

    def finish(self, contact: bool) -> None:
        """The dock ended: contact is a terminal step on the last error; keep the table."""
        if not self.learn:
            return
        if contact and self._s is not None and self._a is not None:
            self.learner.update(self._s, self._a, reward(self._error_px, self.cfg), None)
        self._s = self._a = None
        if self.steps:
            self.store.save(self.learner.q)
