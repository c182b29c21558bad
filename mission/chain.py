"""The chain-formation mission items (paper section 3): their MAV_CMD numbers, read from the
generated dialect module, and their declared params from the dialect XML.

The vehicle runs them in AUTO (`companion.chain_steps`); see `mission.items.check_item`
for what an upload of them gets.
"""

from __future__ import annotations

from mission.dialect import corral as dialect
from mission.dialect.spec import CommandSpec, commands

WAIT_FORMATION_START = dialect.MAV_CMD_CORRAL_WAIT_FORMATION_START
NAV_DOCK = dialect.MAV_CMD_CORRAL_NAV_DOCK
NAV_SEPARATE = dialect.MAV_CMD_CORRAL_NAV_SEPARATE
NAV_HOLD_DOCK_TARGET = dialect.MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET
NAV_CLOSE_RING = dialect.MAV_CMD_CORRAL_NAV_CLOSE_RING

APPROACH_SIDE_ANY = dialect.CORRAL_APPROACH_SIDE_ANY
APPROACH_SIDE_PORT = dialect.CORRAL_APPROACH_SIDE_PORT
APPROACH_SIDE_STARBOARD = dialect.CORRAL_APPROACH_SIDE_STARBOARD
APPROACH_SIDE_STERN = dialect.CORRAL_APPROACH_SIDE_STERN

CHAIN_COMMANDS = frozenset({
    WAIT_FORMATION_START, NAV_DOCK, NAV_SEPARATE, NAV_HOLD_DOCK_TARGET, NAV_CLOSE_RING,
})
SPECS: dict[int, CommandSpec] = {c.id: c for c in commands()}
CHAIN_NAV_COMMANDS = frozenset(c.id for c in SPECS.values() if c.has_location)
"""Those with a position (a destination the boat sails to)."""


def enum_values(name: str) -> frozenset[int]:
    """The values of a dialect enum, as the generated module lists them (no _ENUM_END)."""
    return frozenset(v for v, e in dialect.enums[name].items()
                     if not e.name.endswith("_ENUM_END"))
