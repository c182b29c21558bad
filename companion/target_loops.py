"""Outer loops that fly to geographic targets: a GUIDED/RTL go-to and an AUTO mission.

Both come down to one `TargetFollower`: a drive-through target is flown as a leg
from the previous target (or from where the boat was when it got the target) with
line-of-sight guidance; a loiter target is held with station keeping.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

from companion.chain_steps import DockOrder
from companion.guidance import LineOfSight
from companion.heading_hold import SteadyHeadingKeeping
from companion.mission_executor import MissionEvent, MissionExecutor, NavTarget
from companion.navigation import BodyState, Navigation
from companion.setpoints import HeadingSpeed, Setpoint
from companion.station_keeping import StationKeeping
from params import ParamStore


@dataclass(frozen=True)
class Arrived:
    """A go-to reached its point and now keeps station there."""

    lat_deg: float
    lon_deg: float


OuterLoopEvent = MissionEvent | Arrived
Docker = Callable[[DockOrder, BodyState], Setpoint]
"""Runs the dock a chain step orders (the autopilot's `DockLoop` for that order)."""


class TargetFollower:
    """Turns a stream of `NavTarget`s into setpoints, a new leg or keeper per target."""

    def __init__(self, nav: Navigation, params: ParamStore,
                 cruise_m_s: Callable[[], float]) -> None:
        self.nav = nav
        self.params = params
        self.cruise_m_s = cruise_m_s
        self.target: NavTarget | None = None
        self._loop: LineOfSight | StationKeeping | SteadyHeadingKeeping | None = None

    def update(self, target: NavTarget, state: BodyState) -> HeadingSpeed:
        if target != self.target or self._loop is None:
            self._loop = self._loop_for(target, state)
            self.target = target
        return self._loop.update(state)

    def _loop_for(self, target: NavTarget,
                  state: BodyState) -> LineOfSight | StationKeeping | SteadyHeadingKeeping:
        point = self.nav.to_ne_m(target.lat_deg, target.lon_deg)
        cruise = self.cruise_m_s
        if target.speed_m_s is not None:  # a chain step's own speed (a boom paying out)
            cruise = functools.partial(float, target.speed_m_s)
        if target.loiter and target.heading_rad is not None:
            return SteadyHeadingKeeping(point, target.heading_rad, target.radius_m, cruise)
        if target.loiter:
            return StationKeeping(point, self.params, cruise)
        here = (state.north_m, state.east_m)
        start = here
        prev = self.target
        if prev is not None and (prev.lat_deg, prev.lon_deg) != (target.lat_deg, target.lon_deg):
            # The leg runs from the target just left behind, if she was there.
            prev_ne = self.nav.to_ne_m(prev.lat_deg, prev.lon_deg)
            if math.dist(prev_ne, here) <= prev.radius_m + self.params.get("LOIT_RADIUS"):
                start = prev_ne
        return LineOfSight(start, point, self.params, cruise)


class GoTo:
    """Drive to a point, then keep station on it (GUIDED's go-to, RTL's run home)."""

    def __init__(self, lat_deg: float, lon_deg: float, follower: TargetFollower,
                 on_event: Callable[[OuterLoopEvent], None]) -> None:
        self.follower = follower
        self.on_event = on_event
        radius = follower.params.get("WP_RADIUS")
        self.target = NavTarget(lat_deg, lon_deg, radius, loiter=False)

    def update(self, nav: BodyState) -> HeadingSpeed:
        t = self.target
        if not t.loiter:
            n, e = self.follower.nav.to_ne_m(t.lat_deg, t.lon_deg)
            if math.hypot(n - nav.north_m, e - nav.east_m) <= t.radius_m:
                self.target = NavTarget(t.lat_deg, t.lon_deg,
                                        self.follower.params.get("LOIT_RADIUS"), loiter=True)
                self.on_event(Arrived(t.lat_deg, t.lon_deg))
        return self.follower.update(self.target, nav)


class KeepStation:
    """Keep station on a fixed point (LOITER, GUIDED before a go-to, a finished AUTO)."""

    def __init__(self, lat_deg: float, lon_deg: float, follower: TargetFollower) -> None:
        self.follower = follower
        self.target = NavTarget(lat_deg, lon_deg, follower.params.get("LOIT_RADIUS"),
                                loiter=True)

    def update(self, nav: BodyState) -> HeadingSpeed:
        return self.follower.update(self.target, nav)


class MissionLoop:
    """AUTO: the mission executor says where to go; the follower flies there."""

    def __init__(self, executor: MissionExecutor, follower: TargetFollower,
                 home: Callable[[], tuple[float, float] | None],
                 on_event: Callable[[OuterLoopEvent], None],
                 docker: Docker | None = None) -> None:
        """`docker` flies the docks chain steps order (None: keep station instead)."""
        self.executor = executor
        self.follower = follower
        self.home = home
        self.on_event = on_event
        self.docker = docker
        self.target: NavTarget | None = None

    def update(self, nav: BodyState) -> Setpoint:
        lat, lon = self.follower.nav.to_lat_lon(nav.north_m, nav.east_m)
        target, events = self.executor.step(nav.time_s, lat, lon, self.home() or (lat, lon),
                                            self.follower.params.get("WP_RADIUS"))
        for ev in events:
            self.on_event(ev)
        if isinstance(target, DockOrder):
            if self.docker is not None:
                return self.docker(target, nav)
            target = None
        if target is not None:
            self.target = target
        if self.target is None:  # nothing to fly to yet: keep station here
            self.target = NavTarget(lat, lon, self.follower.params.get("LOIT_RADIUS"), True)
        return self.follower.update(self.target, nav)
