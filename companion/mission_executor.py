"""Runs a stored mission item by item and says where the boat should be going.

Pure logic: it is told the boat's position and the time, and answers with a
`NavTarget` and the events (item reached, current item changed) for the bridge.
The chain-formation items are run by `chain_steps.ChainSteps` (given as `chain`),
which may answer a `DockOrder` instead, and may fail the item (`MissionFailed`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

from companion.geo import distance_bearing
from mission.chain import CHAIN_COMMANDS, WAIT_FORMATION_START
from mission.items import (
    DO_CHANGE_SPEED,
    DO_JUMP,
    DO_SET_HOME,
    NAV_LOITER_TIME,
    NAV_LOITER_UNLIM,
    NAV_RETURN_TO_LAUNCH,
    NAV_WAYPOINT,
    MissionItem,
)

if TYPE_CHECKING:
    from companion.chain_steps import ChainSteps, DockOrder


@dataclass(frozen=True)
class NavTarget:
    lat_deg: float
    lon_deg: float
    radius_m: float
    loiter: bool
    """True once the boat should keep station here rather than drive through."""
    heading_rad: float | None = None
    """Keeping station: hold this heading (a docking target shows its docker one side)."""
    speed_m_s: float | None = None
    """Driving: this speed rather than the cruise speed (a boom paying out)."""


class ItemStatus(Enum):
    RUNNING = "running"
    DONE = "done"
    JUMPED = "jumped"
    FAILED = "failed"



@dataclass(frozen=True)
class ItemReached:
    seq: int


@dataclass(frozen=True)
class CurrentChanged:
    seq: int


@dataclass(frozen=True)
class SpeedChanged:
    speed_m_s: float


@dataclass(frozen=True)
class HomeRequested:
    lat_deg: float | None
    lon_deg: float | None
    """None means "here"."""


@dataclass(frozen=True)
class MissionFinished:
    pass


@dataclass(frozen=True)
class MissionFailed:
    """A chain step failed: the mission stops on item `seq`, keeping station."""

    seq: int
    reason: str


@dataclass(frozen=True)
class StepNotice:
    """A chain step warns of something that does not fail it (held back short of a point)."""

    seq: int
    text: str


MissionEvent = (ItemReached | CurrentChanged | SpeedChanged | HomeRequested | MissionFinished
                | MissionFailed | StepNotice)


class MissionExecutor:
    def __init__(self, items: list[MissionItem], first_seq: int = 0,
                 chain: ChainSteps | None = None) -> None:
        """`first_seq` is 1 under ArduPilot's convention that item 0 is home. Without
        `chain` a chain-formation item keeps station where it found her, never done.
        `items` is this executor's for its whole life: a new mission is a new executor
        (`Autopilot.mission_replaced`), which is what lets `chain_summary` be read once."""
        self._items = items
        self.chain_summary = _chain_summary(items)
        """(formation id of the first formation start or 0, seq of the last chain item
        or -1): what CORRAL_CHAIN_STATUS reads off the whole list on every turn of the
        I/O loop, here found once per mission."""
        self.chain = chain
        self.failed: str | None = None
        """Why the mission stopped on the current item (a chain step failed), or None."""
        self.first_seq = first_seq
        self.current = first_seq if len(items) > first_seq else 0
        self.finished = False
        self._arrived_at_s: float | None = None
        self._jumps_done: dict[int, int] = {}
        self._final_target: NavTarget | None = None
        self._held_at: NavTarget | None = None

    @property
    def items(self) -> list[MissionItem]:
        """The mission, read-only: assigning another list would leave `chain_summary`
        describing the old one."""
        return self._items

    @property
    def has_items(self) -> bool:
        return len(self._items) > self.first_seq

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.finished = False
        self.failed = None
        if self.chain is not None:
            self.chain.reset()
        self._final_target = None
        self._arrived_at_s = None
        self._held_at = None
        self._jumps_done.clear()

    def step(
        self, now_s: float, lat_deg: float, lon_deg: float, home: tuple[float, float],
        default_radius_m: float,
    ) -> tuple[NavTarget | DockOrder | None, list[MissionEvent]]:
        events: list[MissionEvent] = []
        if self.failed is not None:
            return self._held_at, events
        for _ in range(len(self._items) + 1):  # bounded: DO items chain without time passing
            if self.finished or self.current >= len(self._items):
                if not self.finished:
                    self.finished = True
                    if self._final_target is None:  # no way-point at all: stay where she is
                        self._final_target = NavTarget(lat_deg, lon_deg, default_radius_m, True)
                    events.append(MissionFinished())
                return self._final_target, events
            item = self._items[self.current]
            target, status = self._run(item, now_s, lat_deg, lon_deg, home, default_radius_m,
                                       events)
            if status is ItemStatus.JUMPED:
                continue
            if status is ItemStatus.RUNNING:
                return target, events
            if status is ItemStatus.FAILED:
                assert self.chain is not None and self.chain.reason is not None
                self.failed = self.chain.reason
                self._held_at = target if isinstance(target, NavTarget) else None
                events.append(MissionFailed(item.seq, self.failed))
                return self._held_at, events
            events.append(ItemReached(item.seq))
            if target is not None and item.command in (NAV_RETURN_TO_LAUNCH, NAV_LOITER_UNLIM):
                self.finished = True
                self._final_target = NavTarget(target.lat_deg, target.lon_deg, target.radius_m,
                                               True)
                events.append(MissionFinished())
                return self._final_target, events
            if isinstance(target, NavTarget):
                self._final_target = NavTarget(target.lat_deg, target.lon_deg, target.radius_m,
                                               True)
            self._advance(events)
        return self._final_target, events

    def _advance(self, events: list[MissionEvent], to: int | None = None) -> None:
        self.current = self.current + 1 if to is None else to
        self._arrived_at_s = None
        self._held_at = None
        if self.current < len(self._items):
            events.append(CurrentChanged(self.current))

    def _run(
        self, item: MissionItem, now_s: float, lat: float, lon: float,
        home: tuple[float, float], default_radius_m: float, events: list[MissionEvent],
    ) -> tuple[NavTarget | DockOrder | None, ItemStatus]:
        cmd = item.command
        if cmd in CHAIN_COMMANDS and self.chain is not None:
            out = self.chain.run(item, now_s, lat, lon, default_radius_m)
            if self.chain.notice is not None:
                events.append(StepNotice(item.seq, self.chain.notice))
                self.chain.notice = None
            return out
        if cmd in CHAIN_COMMANDS:
            # No chain steps here: keep station where the item found her and never
            # complete it, rather than sail onto a docking target's planned position.
            if self._held_at is None:
                self._held_at = NavTarget(lat, lon, default_radius_m, loiter=True)
            return self._held_at, ItemStatus.RUNNING
        if cmd == DO_CHANGE_SPEED:
            if item.param2 > 0:
                events.append(SpeedChanged(item.param2))
            return None, ItemStatus.DONE
        if cmd == DO_SET_HOME:
            if item.param1 == 1:
                events.append(HomeRequested(None, None))
            else:
                events.append(HomeRequested(item.lat_deg, item.lon_deg))
            return None, ItemStatus.DONE
        if cmd == DO_JUMP:
            target_seq, repeats = int(item.param1), int(item.param2)
            done = self._jumps_done.get(item.seq, 0)
            if repeats < 0 or done < repeats:
                self._jumps_done[item.seq] = done + 1
                events.append(ItemReached(item.seq))
                self._advance(events, to=target_seq)
                return None, ItemStatus.JUMPED
            return None, ItemStatus.DONE
        if cmd == NAV_RETURN_TO_LAUNCH:
            t_lat, t_lon = home
        elif item.x == 0 and item.y == 0:
            t_lat, t_lon = lat, lon
        else:
            t_lat, t_lon = item.lat_deg, item.lon_deg
        radius = item.param2 if cmd == NAV_WAYPOINT and item.param2 > 0 else default_radius_m
        target = NavTarget(t_lat, t_lon, radius, loiter=False)
        dist, _ = distance_bearing(lat, lon, t_lat, t_lon)
        if self._arrived_at_s is None and dist <= radius:
            self._arrived_at_s = now_s
        if self._arrived_at_s is None:
            return target, ItemStatus.RUNNING
        hold_s = {NAV_WAYPOINT: item.param1, NAV_LOITER_TIME: item.param1}.get(cmd, 0.0)
        hold_s = 0.0 if math.isnan(hold_s) else max(0.0, hold_s)
        if now_s - self._arrived_at_s < hold_s:
            return NavTarget(t_lat, t_lon, radius, loiter=True), ItemStatus.RUNNING
        return target, ItemStatus.DONE


def _chain_summary(items: list[MissionItem]) -> tuple[int, int]:
    formation = next((int(i.param1) for i in items if i.command == WAIT_FORMATION_START), 0)
    last = max((s for s, i in enumerate(items) if i.command in CHAIN_COMMANDS), default=-1)
    return formation, last
