"""Which outer loop flies the boat in each mode (the paper's switch B, Fig. 5).

Entering a mode builds that mode's loop afresh, so nothing of the last mode's
loop (a leg's integral, a held heading, stale sticks) carries over:

| mode   | outer loop                                               |
|--------|----------------------------------------------------------|
| MANUAL | the pilot's sticks (`manual.ManualLoop`)                 |
| HOLD   | none: thrusters stopped                                  |
| LOITER | station keeping where she is                             |
| GUIDED | station keeping where she is, then each go-to            |
| RTL    | go to home, then station keeping there                   |
| AUTO   | the mission (`target_loops.MissionLoop`); once done, LOITER |
| DOCK   | the dock (`docking.dock_mode.DockLoop`), which the dock command installs |
"""

from __future__ import annotations

from collections.abc import Callable

from companion.manual import ManualLoop
from companion.mission_executor import MissionExecutor
from companion.modes import Mode
from companion.navigation import BodyState, Navigation
from companion.setpoints import STOP, OuterLoop, Setpoint
from companion.target_loops import (
    Docker,
    GoTo,
    KeepStation,
    MissionLoop,
    OuterLoopEvent,
    TargetFollower,
)
from params import ParamStore


class ModeManager:
    def __init__(self, nav: Navigation, params: ParamStore, cruise_m_s: Callable[[], float],
                 home: Callable[[], tuple[float, float] | None],
                 on_event: Callable[[OuterLoopEvent], None],
                 docker: Docker | None = None) -> None:
        """`docker` flies the docks of AUTO's chain steps (`MissionLoop`)."""
        self.docker = docker
        self.nav = nav
        self.home = home
        self.params = params
        self.cruise_m_s = cruise_m_s
        self.on_event = on_event
        self.mode = Mode.HOLD
        self.loop: OuterLoop | None = None
        self.manual: ManualLoop | None = None

    def enter(self, mode: Mode, now_s: float, executor: MissionExecutor) -> None:
        """Switch to `mode` with a fresh loop (the caller has checked that it may)."""
        self.mode = mode
        self.loop = None
        self.manual = ManualLoop(now_s, self.params.get("MANUAL_TIMEOUT")) \
            if mode is Mode.MANUAL else None
        if mode in (Mode.MANUAL, Mode.HOLD, Mode.DOCK) or not self.nav.has_position(now_s):
            return
        follower = TargetFollower(self.nav, self.params, self.cruise_m_s)
        lat, lon = self.nav.position()
        home = self.home()
        if mode is Mode.AUTO and not executor.finished:
            self.loop = MissionLoop(executor, follower, self.home, self.on_event, self.docker)
        elif mode is Mode.RTL and home is not None:
            self.loop = GoTo(*home, follower, self.on_event)
        else:  # LOITER, GUIDED, and AUTO with its mission done
            self.loop = KeepStation(lat, lon, follower)

    def go_to(self, lat_deg: float, lon_deg: float) -> None:
        """GUIDED: a new point to drive to (the leg starts where she is)."""
        follower = TargetFollower(self.nav, self.params, self.cruise_m_s)
        self.loop = GoTo(lat_deg, lon_deg, follower, self.on_event)

    def setpoint(self, state: BodyState | None, now_s: float) -> Setpoint:
        if self.manual is not None:
            return self.manual.setpoint(now_s)
        if self.loop is None or state is None or not self.nav.has_position(now_s):
            return STOP  # nowhere to steer from: thrusters at zero (see `failsafe`)
        return self.loop.update(state)
