"""`corral sim --boards-on BUS`: only the water and the boards, for a companion elsewhere.

SITL across processes: one simulated boat whose GNSS, compass, IMU and thruster boards are
DroneCAN nodes on a python-can bus (`udp_multicast` between processes on one machine),
in real time, with no companion inside. `corral run` with `[boards] kind = "can"` on the
same bus flies it, exactly as it would fly a boat (examples/corral.toml).
"""

from __future__ import annotations

import numpy as np

from companion.can.bus import BusSpec, open_bus
from companion.clock import WallClock
from sim.can_nodes import SimCanBoards, SimCanPlant
from sim.scenarios import Scenario
from sim.world import World, WorldSpec

FAR_BEHIND_S = 0.5  # a slow machine: pace afresh rather than rush to catch up


class BoardsOnly:
    def __init__(self, spec: BusSpec, seed: int, scenario: Scenario) -> None:
        self.world = World(WorldSpec(environment=scenario.environment), seed=seed)
        self.boat = self.world.add_boat(0.0, 0.0, 0.0)
        self.bus = open_bus(spec)
        self.boards = SimCanBoards(self.boat, self.bus, self.world.clock,
                                   np.random.default_rng(np.random.SeedSequence([seed, 0xCA])))
        self.plant = SimCanPlant(self.world, [self.boards])
        self._stop = False

    def stop(self) -> None:
        self._stop = True

    def run(self, duration_s: float | None = None, speedup: float = 1.0) -> None:
        wall = WallClock()
        dt = self.world.spec.dt_s
        next_s = wall.now_s()
        while not self._stop and (duration_s is None or self.world.time_s < duration_s - 1e-9):
            self.plant.step()
            next_s += dt / speedup
            now = wall.now_s()
            if now - next_s > FAR_BEHIND_S:
                next_s = now
            wall.sleep_s(next_s - now)

    def close(self) -> None:
        self.bus.shutdown()
