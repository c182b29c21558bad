"""Rigs for the boards contract: one simulated boat behind each implementation of `Boards`.

`SimRig`: the simulator's in-process `SimBoards`. `CanRig`: the simulator's boards as
DroneCAN nodes (`sim.can_nodes`) on a python-can virtual bus, and the companion's
`CanBoards` on its own connection to the same bus. Truth is the simulated hull.
"""

from __future__ import annotations

import itertools

import can
import numpy as np

from companion.boards import Boards
from companion.can.boards import CanBoards, CanBoardsConfig
from companion.can.bus import BusSpec, open_bus
from sim.can_nodes import SimCanBoards, SimCanPlant
from sim.world import SimBoards, SimBoat, World

_channels = itertools.count()


class SimRig:
    name = "sim"

    def __init__(self, seed: int = 1) -> None:
        self.world = World(seed=seed)
        self.boat: SimBoat = self.world.add_boat(0.0, 0.0, 0.0)
        self.boards: Boards = SimBoards(self.boat)

    def step(self) -> None:
        self.world.step()

    def close(self) -> None:
        pass


class CanRig:
    name = "can"

    def __init__(self, seed: int = 1, config: CanBoardsConfig | None = None,
                 log: can.Listener | None = None) -> None:
        self.world = World(seed=seed)
        self.boat = self.world.add_boat(0.0, 0.0, 0.0)
        self.channel = f"corral-test-{next(_channels)}"
        self.sim_bus = can.Bus(interface="virtual", channel=self.channel)
        self.nodes = SimCanBoards(self.boat, self.sim_bus, self.world.clock,
                                  np.random.default_rng(seed))
        self.plant = SimCanPlant(self.world, [self.nodes])
        self.spec = BusSpec("virtual", self.channel)
        self.can_boards = CanBoards(lambda: open_bus(self.spec), self.world.clock,
                                    config or CanBoardsConfig(shared_timebase=True), log)
        self.boards: Boards = self.can_boards

    def step(self) -> None:
        self.plant.step()

    def close(self) -> None:
        if self.can_boards.node.bus is not None:
            self.can_boards.node.bus.shutdown()
        self.sim_bus.shutdown()


def run(rig: SimRig | CanRig, seconds: float, left: float | None = None,
        right: float | None = None) -> list:
    """Step the rig like the autopilot would: step, read, command; returns the frames."""
    frames = []
    for _ in range(round(seconds / rig.world.spec.dt_s)):
        rig.step()
        frames.append(rig.boards.read())
        if left is not None and right is not None:
            rig.boards.command_thrusters(left, right)
    return frames
