"""Mission items: the fields of MISSION_ITEM_INT, and which ones this vehicle accepts.

Items are kept exactly as uploaded (integer degE7 positions), so a download returns
what the GCS sent bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from enum import IntEnum


class MissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2


# MAV_CMD numbers (common.xml) this vehicle executes or stores.
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_SET_HOME = 179
FENCE_POLYGON_VERTEX_INCLUSION = 5001
FENCE_POLYGON_VERTEX_EXCLUSION = 5002
FENCE_CIRCLE_INCLUSION = 5003
FENCE_CIRCLE_EXCLUSION = 5004
RALLY_POINT = 5100

NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH})
ACCEPTED_COMMANDS: dict[MissionType, frozenset[int]] = {
    MissionType.MISSION: NAV_COMMANDS | {DO_JUMP, DO_CHANGE_SPEED, DO_SET_HOME},
    MissionType.FENCE: frozenset({
        FENCE_POLYGON_VERTEX_INCLUSION, FENCE_POLYGON_VERTEX_EXCLUSION,
        FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION,
    }),
    MissionType.RALLY: frozenset({RALLY_POINT}),
}
POSITIONED_COMMANDS = NAV_COMMANDS | ACCEPTED_COMMANDS[MissionType.FENCE] | {RALLY_POINT}

# MAV_FRAME values for a position given as latitude/longitude (float or degE7 forms).
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
MISSION_FRAME = 2


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT values this vehicle reports."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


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
        return asdict(self)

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
    """Whether this vehicle can accept the item in a mission of that type."""
    if item.command not in ACCEPTED_COMMANDS[mission_type]:
        return MissionResult.UNSUPPORTED
    for i, p in enumerate((item.param1, item.param2, item.param3, item.param4, item.z)):
        if math.isinf(p):  # NaN is a legal "unset" in several commands; infinity never is
            return MissionResult(MissionResult.INVALID_PARAM1 + i if i < 4 else 12)
    if item.command in POSITIONED_COMMANDS:
        if item.frame not in GLOBAL_FRAMES:
            return MissionResult.UNSUPPORTED_FRAME
        if not -90e7 <= item.x <= 90e7:
            return MissionResult.INVALID_PARAM5_X
        if not -180e7 <= item.y <= 180e7:
            return MissionResult.INVALID_PARAM6_Y
    elif item.frame not in GLOBAL_FRAMES | {MISSION_FRAME}:
        return MissionResult.UNSUPPORTED_FRAME
    if item.command == DO_CHANGE_SPEED and not (item.param2 == -1 or 0 < item.param2 <= 5.0):
        return MissionResult.INVALID_PARAM2
    if item.command == NAV_WAYPOINT and item.param2 < 0:
        return MissionResult.INVALID_PARAM2
    if item.command == NAV_LOITER_TIME and not item.param1 >= 0:
        return MissionResult.INVALID_PARAM1
    return MissionResult.ACCEPTED


def check_plan(items: list[MissionItem], mission_type: MissionType) -> MissionResult:
    """Checks that need the whole list (jump targets)."""
    for item in items:
        if item.command == DO_JUMP and not 0 <= int(item.param1) < len(items):
            return MissionResult.INVALID_PARAM1
    return MissionResult.ACCEPTED
