"""MAVSDK 4.x (the real C++ library) as a ground station, and the helpers tests share."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from contextlib import contextmanager

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mavlink_direct import MavlinkDirect, MavlinkMessage
from mavsdk.plugins.mission_raw import MissionItem as MavsdkItem

from companion.clock import WallClock
from mission.items import MissionItem


@contextmanager
def mavsdk_on(port: int) -> Iterator[Mavsdk]:
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection(f"udpin://127.0.0.1:{port}")
    try:
        yield m
    finally:
        m.destroy()


def to_mavsdk(items: list[MissionItem]) -> list[MavsdkItem]:
    return [MavsdkItem(i.seq, i.frame, i.command, 1 if i.seq == 0 else 0, i.autocontinue,
                        i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z, 0) for i in items]


def key(item: MavsdkItem) -> tuple:
    params = tuple("nan" if math.isnan(p) else p for p in
                   (item.param1, item.param2, item.param3, item.param4, item.z))
    return (item.seq, item.frame, item.command, item.autocontinue, *params, item.x, item.y)


def retry(action, timeout_s: float = 15.0):  # type: ignore[no-untyped-def]
    """Call until it stops raising (e.g. arming while the GPS gets its first fix)."""
    clock = WallClock()
    end = clock.now_s() + timeout_s
    while True:
        try:
            return action()
        except Exception:
            if clock.now_s() > end:
                raise
            clock.sleep_s(0.2)


def send_command_long(direct: MavlinkDirect, command: int, *params: float) -> int:
    """A raw COMMAND_LONG through MAVSDK; returns the MAV_RESULT of its ack."""
    p = [*params, *([0.0] * (7 - len(params)))]
    fields = {"target_system": 1, "target_component": 1, "command": command,
              "confirmation": 0}
    fields.update({f"param{i + 1}": (None if math.isnan(v) else v) for i, v in enumerate(p)})
    text = json.dumps(fields)  # MAVSDK's JSON turns null into NaN on the wire
    ack = direct.send_command(MavlinkMessage("COMMAND_LONG", 0, 0, 1, 1, text))
    return int(json.loads(ack.fields_json)["result"])
