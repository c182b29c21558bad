"""The simulated boards as a `corral run` backend: one boat on the default lake.

`corral run` with no boards configured looks this up by name (`companion.service`), so
the onboard service can be tried on a laptop with nothing plugged in. The world is the
runner's plant, paced to real time; its seed is fixed, as every random source is seeded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from companion.service import OpenedBoards
from sim.world import SimBoards, World, WorldSpec

SEED = 0


def open_simulated_boards(boards_config: dict[str, Any],
                          bus_log: Path | None = None) -> OpenedBoards:
    """`bus_log` is for bus backends; the simulated boards have no bus."""
    world = World(WorldSpec(), seed=SEED)
    boat = world.add_boat(0.0, 0.0, 0.0)
    return OpenedBoards(SimBoards(boat), world.clock, plant=world)
