"""Mission items: the fields of MISSION_ITEM_INT, and which ones this vehicle accepts.

Items are kept exactly as uploaded (integer degE7 positions), so a download returns
what the GCS sent bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from companion.limits import SPEED_MAX_M_S
from mission.chain import CHAIN_COMMANDS, CHAIN_NAV_COMMANDS, SPECS, enum_values


class MissionType(IntEnum):
    """The lists this vehicle keeps (MAV_MISSION_TYPE)."""

    MISSION = mavlink.MAV_MISSION_TYPE_MISSION
    FENCE = mavlink.MAV_MISSION_TYPE_FENCE
    RALLY = mavlink.MAV_MISSION_TYPE_RALLY


# The MAV_CMD numbers this vehicle executes or stores, under short names for the executor.
NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
DO_JUMP = mavlink.MAV_CMD_DO_JUMP
DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
DO_SET_HOME = mavlink.MAV_CMD_DO_SET_HOME
FENCE_POLYGON_VERTEX_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
FENCE_POLYGON_VERTEX_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
FENCE_CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
FENCE_CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT

NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH})
ACCEPTED_COMMANDS: dict[MissionType, frozenset[int]] = {
    MissionType.MISSION: NAV_COMMANDS | {DO_JUMP, DO_CHANGE_SPEED, DO_SET_HOME} | CHAIN_COMMANDS,
    MissionType.FENCE: frozenset({
        FENCE_POLYGON_VERTEX_INCLUSION, FENCE_POLYGON_VERTEX_EXCLUSION,
        FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION,
    }),
    MissionType.RALLY: frozenset({RALLY_POINT}),
}
POSITIONED_COMMANDS = (NAV_COMMANDS | ACCEPTED_COMMANDS[MissionType.FENCE] | {RALLY_POINT}
                       | CHAIN_NAV_COMMANDS)
MOVING_COMMANDS = NAV_COMMANDS | CHAIN_NAV_COMMANDS
"""Items that take the boat somewhere (a DO_JUMP loop needs one)."""

# MAV_FRAME values for a position given as latitude/longitude (float or degE7 forms).
GLOBAL_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
MISSION_FRAME = mavlink.MAV_FRAME_MISSION

# MAV_MISSION_RESULT from the wire library, under its names without the prefix
# (`MissionResult.INVALID_PARAM1`); the numbers are pymavlink's, never copied here.
MissionResult = IntEnum("MissionResult", {  # type: ignore[misc]
    e.name.removeprefix("MAV_MISSION_"): value
    for value, e in mavlink.enums["MAV_MISSION_RESULT"].items()
    if not e.name.endswith("_ENUM_END")
})

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
_PARAM_RESULTS = (MissionResult.INVALID_PARAM1, MissionResult.INVALID_PARAM2,
                  MissionResult.INVALID_PARAM3, MissionResult.INVALID_PARAM4,
                  MissionResult.INVALID_PARAM7)
SPEED_MIN_M_S = 0.05  # DO_CHANGE_SPEED below this is a typo, not a speed
SPEED_NO_CHANGE = -1.0


@dataclass(frozen=True)
class MissionItem:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    """Latitude in degE7 for global frames, otherwise a local value scaled by 1e4."""
    y: int
    z: float
    mission_type: int = MissionType.MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    def comparable(self) -> tuple:
        """The fields a download must return unchanged, with NaN made comparable."""
        floats = tuple("nan" if math.isnan(v) else v
                       for v in (self.param1, self.param2, self.param3, self.param4, self.z))
        return (self.seq, self.frame, self.command, *floats, self.x, self.y)

    def to_dict(self) -> dict[str, float]:
        # Flat fields: a plain read, not `asdict`'s deep copy (the mission file's hot path).
        return {name: getattr(self, name) for name in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict[str, float]) -> MissionItem:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})  # type: ignore[arg-type]


def item(seq: int, frame: int, command: int, param1: float = 0.0, param2: float = 0.0,
         param3: float = 0.0, param4: float = 0.0, x: int = 0, y: int = 0, z: float = 0.0,
         current: int = 0, autocontinue: int = 1,
         mission_type: int = MissionType.MISSION) -> MissionItem:
    """A mission item in the order a plan lists its fields (command, params, position)."""
    return MissionItem(seq, frame, command, current, autocontinue, param1, param2, param3,
                       param4, x, y, z, mission_type)


def check_item(item: MissionItem, mission_type: MissionType) -> MissionResult:
    """Whether this vehicle can accept the item in a mission of that type.

    Refused here is everything the executor could not carry out: an infinity anywhere,
    a NaN where a value is required (NaN is the spec's "unset" only for optional
    params), a jump that is not a whole item number or repeat count, a position
    outside the globe, and DO_SET_HOME / DO_CHANGE_SPEED values the matching commands
    would refuse. The chain-formation items are held to the ranges their dialect
    declares (`_check_chain`).
    """
    if item.command not in ACCEPTED_COMMANDS[mission_type]:
        return MissionResult.UNSUPPORTED
    for result, p in zip(_PARAM_RESULTS, _floats(item), strict=True):
        if not _is_number(p) or math.isinf(p):
            return result
    for result, v in ((MissionResult.INVALID_PARAM5_X, item.x),
                      (MissionResult.INVALID_PARAM6_Y, item.y)):
        if not _is_int(v) or not INT32_MIN <= v <= INT32_MAX:
            return result
    cmd = item.command
    if cmd in POSITIONED_COMMANDS or (cmd == DO_SET_HOME and item.param1 == 0):
        if item.frame not in GLOBAL_FRAMES:
            return MissionResult.UNSUPPORTED_FRAME
        if not -90e7 <= item.x <= 90e7:
            return MissionResult.INVALID_PARAM5_X
        if not -180e7 <= item.y <= 180e7:
            return MissionResult.INVALID_PARAM6_Y
    elif item.frame not in GLOBAL_FRAMES | {MISSION_FRAME}:
        return MissionResult.UNSUPPORTED_FRAME
    if cmd == DO_JUMP:
        if not _whole(item.param1) or item.param1 < 0:  # the item number to go to
            return MissionResult.INVALID_PARAM1
        if not _whole(item.param2) or item.param2 < -1:  # repeats; -1 is "for ever"
            return MissionResult.INVALID_PARAM2
    if cmd == DO_CHANGE_SPEED:
        # As MAV_CMD_DO_CHANGE_SPEED the command; -2 ("back to default") is refused
        # because the executor has no default to go back to.
        speed = item.param2
        if not (speed == SPEED_NO_CHANGE or SPEED_MIN_M_S <= speed <= SPEED_MAX_M_S):
            return MissionResult.INVALID_PARAM2
    if cmd == DO_SET_HOME and item.param1 not in (0, 1):  # 1 here, 0 at x/y
        return MissionResult.INVALID_PARAM1
    if cmd == NAV_WAYPOINT and item.param2 < 0:
        return MissionResult.INVALID_PARAM2
    if cmd == NAV_LOITER_TIME and not item.param1 >= 0:
        return MissionResult.INVALID_PARAM1
    if cmd in CHAIN_COMMANDS:
        return _check_chain(item)
    return MissionResult.ACCEPTED


def _check_chain(item: MissionItem) -> MissionResult:
    """A chain-formation item against corral.xml: each declared param 1-4 within its
    minValue/maxValue, whole where the increment is 1, one of its enum's values, NaN only
    where NaN is the declared default. Params the dialect leaves reserved are ignored, as
    the spec says a receiver should."""
    spec = SPECS[item.command]
    values = (item.param1, item.param2, item.param3, item.param4)
    for index, (value, result) in enumerate(zip(values, _PARAM_RESULTS, strict=False), 1):
        p = spec.param(index)
        if p is None:
            continue
        if math.isnan(value):
            if not p.nan_allowed:
                return result
            continue
        if not p.min_value <= value <= p.max_value or (p.whole and not _whole(value)):
            return result
        if p.enum and value not in enum_values(p.enum):
            return result
        if p.units == "m/s" and value != 0 and not SPEED_MIN_M_S <= value <= SPEED_MAX_M_S:
            return result  # 0 is "keep the current speed"; the rest as DO_CHANGE_SPEED
    return MissionResult.ACCEPTED


def check_plan(items: list[MissionItem], mission_type: MissionType) -> MissionResult:
    """Checks that need the whole list: jump targets, and loops that cannot move the boat."""
    for seq, item in enumerate(items):
        if item.command != DO_JUMP:
            continue
        if not _whole(item.param1) or not 0 <= item.param1 < len(items):
            return MissionResult.INVALID_PARAM1
        target = int(item.param1)
        if target <= seq and not any(i.command in MOVING_COMMANDS for i in items[target:seq]):
            return MissionResult.INVALID_PARAM1  # a loop of DO items only: spins, never sails
    return MissionResult.ACCEPTED


def _floats(item: MissionItem) -> tuple[float, float, float, float, float]:
    return item.param1, item.param2, item.param3, item.param4, item.z


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _whole(v: float) -> bool:
    """A finite whole number (what `int()` may take without losing or raising)."""
    return _is_number(v) and math.isfinite(v) and v == int(v)
