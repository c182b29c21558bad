"""The chain-formation steps of a mission (paper section 3), as the executor runs them.

Pure logic beside `mission_executor`: told the time, the boat's position and heading,
what the other boats last said of their own steps (CORRAL_CHAIN_STATUS, `PeerChain`),
their positions (`Partners`) and how the dock it asked for is going (`DockReport`); it
answers where the boat should go (a `NavTarget`, or a `DockOrder` the mission loop
turns into a `DockLoop`), whether the item is running, done or failed, and what the
boat reports about its step (`ChainReport`).

Each item runs until / fails when:
- WAIT_FORMATION_START: the station's start with the same formation id / p2 s without it.
- NAV_DOCK, NAV_CLOSE_RING: its target reports HOLDING_TARGET for us (meanwhile she keeps
  station clear of it), the dock makes contact, and LATCHED (RING_CLOSED) has been said
  for CHAIN_LATCH_S / p2 s without contact, or CHAIN_DOCK_TRIES docks aborted (target
  lost; each abort before that starts a new dock from loop B).
- NAV_SEPARATE: within its accept radius of the point, driven at p2, or held back by
  the water within CHAIN_HELD_M of it / the boom is out; both measured as: less than
  CHAIN_STALL_M closed on the point in CHAIN_STALL_S.
- NAV_HOLD_DOCK_TARGET: its partner reports LATCHED or RING_CLOSED with partner = us /
  p2 s without it. Each such report (system, seq) ends one hold only: for N = 2 the
  first boat holds twice for the same docker, once for its dock and once for the ring.

Pause and resume: the executor is stepped only while AUTO flies; a gap longer than
`PAUSE_GAP_S` between two steps is a pause, which counts against no timeout, and a dock
under way starts afresh (a new `DockOrder`) on resume. A failure keeps the boat on the
item, keeping station clear of the target (where it waited for it); MISSION_START or
DO_SET_MISSION_CURRENT tries the item again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum, IntEnum

from companion.docking.dock_mode import DockEnd
from companion.docking.partners import PartnerFix, Partners
from companion.geo import LocalFrame, distance_bearing
from companion.mission_executor import ItemStatus as StepStatus
from companion.mission_executor import NavTarget
from mission import chain
from mission.dialect import corral
from mission.items import MissionItem
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("CHAIN_STALE_S", ParamType.REAL32, 10.0, 1.0, 120.0, "s",
             "Chain: another boat's CORRAL_CHAIN_STATUS older than this is not believed."),
    ParamDef("CHAIN_CLEAR_M", ParamType.REAL32, 6.0, 2.0, 100.0, "m",
             "Chain: waiting for a docking target, or after a failed dock, keep station at "
             "least this far from it."),
    ParamDef("CHAIN_LATCH_S", ParamType.REAL32, 2.0, 0.0, 30.0, "s",
             "Chain: after contact, report LATCHED this long (so the target hears it) "
             "before the dock item is reached."),
    ParamDef("CHAIN_DOCK_TRIES", ParamType.INT32, 3, 1, 20, "",
             "Chain: a dock that aborts (target lost) starts again from loop B, within its "
             "timeout, until this many have aborted; then the mission fails."),
    ParamDef("CHAIN_STALL_S", ParamType.REAL32, 30.0, 5.0, 600.0, "s",
             "Chain: NAV_SEPARATE fails (boom out) when in this long it has not closed "
             "CHAIN_STALL_M on its point."),
    ParamDef("CHAIN_STALL_M", ParamType.REAL32, 1.0, 0.1, 20.0, "m",
             "Chain: the progress NAV_SEPARATE must make every CHAIN_STALL_S."),
    ParamDef("CHAIN_HELD_M", ParamType.REAL32, 4.0, 0.0, 50.0, "m",
             "Chain: a NAV_SEPARATE that stalls this near its point while the boom is not "
             "out (the partner nearer than 0.9 of it) is held back by the water on the "
             "booms: it is done, with a NOTICE, and she keeps pushing for the point. "
             "0: every stall fails."),
    ParamDef("CHAIN_LINEUP_M", ParamType.REAL32, 4.0, 0.0, 20.0, "m",
             "Chain: a dock on one side of the target (NAV_DOCK p3 stern, port or starboard) "
             "first drives to the point this far off that side of her reported position "
             "and heading, going round her, and comes in from there; 0 goes straight in. "
             "Keep it within DOCK_ACQ_RANGE, so the camera takes over from there."),
    ParamDef("CHAIN_LINEUP_SPD", ParamType.REAL32, 0.8, 0.0, 3.0, "m/s",
             "Chain: speed to the line-up point (CHAIN_LINEUP_M); 0 keeps the mission's "
             "(the approach speed, which is for the last metres)."),
)

BOOM_OUT_SHARE = 0.9
"""A separating boat this share of the boom's length (NAV_SEPARATE p1) or more from the
partner she left, centre to centre, may have run the boom out. Whole booms in a current
bow and so span less than their length: 10 m bowed 1.5 m at its middle spans 9.4 m
(a shallow parabola, L ≈ c + 8 d² / 3c). Nearer than this the boom is not what stops her."""
PASS_CLEAR_M = 2.0
"""A separating boat whose way to her point runs nearer than this to the partner's
centre goes round her, by a point this far to her side: two 1 m hulls and a margin for
the GPS and the swing of the partner's heading."""
DETOUR_REACHED_M = 0.75
LINEUP_REACHED_M = 1.0
"""A docker this near her line-up point, or anywhere in the cone of `LINEUP_CONE` off the
target's side, is lined up and docks from there."""
LINEUP_CONE = 0.35
"""Lateral offset over distance off the target's side still counted as lined up (19°):
a docker already coming in from that side (a holder that shows her stern to the
docker's station, as with no current known) goes straight in."""
LINEUP_PROGRESS = 12
"""The approach progress (of the protocol's 0-24) the line-up reports at most, by the
share of the way to its point closed; the dock's own 0-24 follows, never below it."""
LINEUP_RELEG_M = 0.5
"""The line-up leg is drawn anew when its point has moved this far (as loop B's)."""
LINEUP_STALE_S = 3.0
"""A target's report older than this does not place the line-up point (DOCK_GPS_STALE's
default: a holder swept at 0.3 m/s is 1 m off in 3 s); meanwhile the last leg holds."""
ROUND_CLEAR_M = 3.0
"""The way to the line-up point keeps at least this from the target's centre (less only
for a CHAIN_LINEUP_M within a metre of it): her 1 m hull, the docker's, the swing of her
heading and her GPS. It goes by the two corners on the docker's side of a square round
her, ahead and astern of her beam, a metre further out than this (a corner counts as
reached a metre short): the straight legs between visible corners stay this far off."""
HULLS_M = 1.0
"""Two half hulls: the least clearance the way round may keep."""
RETRY_MIN_S = 1.0
"""A dock aborted with less of its timeout left than this is not tried again."""
PAUSE_GAP_S = 1.5
"""Longer than this between two steps (which come at 2 Hz or faster while AUTO flies)
is a pause: HOLD, another mode, or no position."""

ChainState = IntEnum("ChainState", {  # type: ignore[misc]
    e.name.removeprefix("CORRAL_CHAIN_STATE_"): value
    for value, e in corral.enums["CORRAL_CHAIN_STATE"].items()
    if not e.name.endswith("_ENUM_END")
})
"""CORRAL_CHAIN_STATE from the dialect, under its names without the prefix."""

DOCK_COMMANDS = frozenset({chain.NAV_DOCK, chain.NAV_CLOSE_RING})
RELEASING = frozenset({ChainState.LATCHED, ChainState.RING_CLOSED})
"""What a docker reports that ends its target's NAV_HOLD_DOCK_TARGET."""


@dataclass(frozen=True)
class ChainConfig:
    stale_s: float
    clear_m: float
    latch_s: float
    dock_tries: int
    stall_s: float
    stall_m: float
    held_m: float
    lineup_m: float
    lineup_m_s: float

    @classmethod
    def from_params(cls, params: ParamStore) -> ChainConfig:
        g = params.get
        return cls(g("CHAIN_STALE_S"), g("CHAIN_CLEAR_M"), g("CHAIN_LATCH_S"),
                   int(g("CHAIN_DOCK_TRIES")), g("CHAIN_STALL_S"), g("CHAIN_STALL_M"),
                   g("CHAIN_HELD_M"), g("CHAIN_LINEUP_M"), g("CHAIN_LINEUP_SPD"))


DEFAULT_CONFIG = ChainConfig(*(int(d.default) if d.type is ParamType.INT32 else d.default
                               for d in PARAMS))


@dataclass(frozen=True)
class PeerStatus:
    """One CORRAL_CHAIN_STATUS another boat sent, as heard (our clock)."""

    system_id: int
    formation_id: int
    seq: int
    command: int
    state: int
    partner: int
    progress: int
    heard_s: float


class PeerChain:
    """Each other boat's last CORRAL_CHAIN_STATUS (the bridge fills it, as `Partners`)."""

    MAX_SYSTEMS = 255

    def __init__(self) -> None:
        self._last: dict[int, PeerStatus] = {}

    def heard(self, status: PeerStatus) -> None:
        if 1 <= status.system_id <= self.MAX_SYSTEMS:
            self._last[status.system_id] = status

    def status(self, system_id: int) -> PeerStatus | None:
        return self._last.get(system_id)

    def all(self) -> list[PeerStatus]:
        return [self._last[k] for k in sorted(self._last)]


@dataclass(frozen=True)
class DockOrder:
    """Dock with `partner` now: the mission loop runs a `DockLoop` for each new `order`."""

    partner: int
    timeout_s: float
    """What is left of the item's timeout (inf: none)."""
    order: int


@dataclass(frozen=True)
class DockReport:
    """How the dock the autopilot runs for `order` is going."""

    order: int
    progress: int
    servoing: bool
    """Outer loop A (the camera has the partner)."""
    end: DockEnd | None


@dataclass(frozen=True)
class ChainContext:
    """What the chain steps read besides position and time; all of it plain data."""

    system_id: Callable[[], int]
    heading_rad: Callable[[], float]
    peers: PeerChain
    partners: Partners
    dock: Callable[[], DockReport | None]
    config: Callable[[], ChainConfig] = lambda: DEFAULT_CONFIG


class StartAnswer(Enum):
    """The answer to the station's formation start (COMMAND_LONG 31100)."""

    ACCEPTED = "accepted"
    """Released from the wait (or already released by an earlier copy of this start)."""
    NOT_YET = "not yet"
    """The mission waits on this formation, but not now (in transit, paused): retry."""
    NOT_OURS = "not ours"
    """The mission has no wait for this formation."""


@dataclass(frozen=True)
class ChainReport:
    """What CORRAL_CHAIN_STATUS says of the step being run."""

    state: int
    partner: int = 0
    progress: int = 0


@dataclass
class _Step:
    """The state of the one chain item being run; a fresh one per item."""

    seq: int
    last_s: float
    active_s: float = 0.0
    """Time the step has been flown, pauses left out (what timeouts count)."""
    resumed: bool = False
    keep_at: tuple[float, float] | None = None
    """Where she keeps station while the step waits, or after it failed."""
    cleared: bool = False
    heading_rad: float | None = None
    docking: bool = False
    order: int = 0
    latched_at_s: float | None = None
    attempts: int = 0
    """Docks of this item that ended without contact."""
    best_m: float = math.inf
    best_at_s: float = 0.0
    detour: tuple[float, float] | None = None
    """A NAV_SEPARATE's way round the partner, when the way to its point runs through
    her: the (north, east) m from her reported position to the point it passes by;
    None once passed (or never needed)."""
    detour_checked: bool = False
    lined_up: bool = False
    """A dock on one side of the target: she has reached her line-up point (or needs
    none); again False when an aborted dock finds her out of line."""
    round_side: int = 0
    """+1 / -1: the side of the target (right / left of the line from her to the
    line-up point) the docker goes round by; 0 before it is chosen."""
    round_leg: int | None = None
    """Which of (forward corner, aft corner, line-up point) she drives to."""
    lineup_goal: tuple[float, float] | None = None
    lineup_from_m: float | None = None
    lineup_left_m: float = 0.0
    lineup_progress: int = 0
    report: ChainReport = field(default_factory=lambda: ChainReport(ChainState.IDLE))


class ChainSteps:
    def __init__(self, context: ChainContext) -> None:
        self.ctx = context
        self.reason: str | None = None
        """Why the last step failed (said as STATUSTEXT "Chain: ...")."""
        self.notice: str | None = None
        """A notice from the last step that did not fail it (said once as a NOTICE STATUSTEXT
        "Chain: ...", then cleared by whoever said it)."""
        self.report = ChainReport(ChainState.IDLE)
        self._step: _Step | None = None
        self._orders = 0
        self._released: set[int] = set()
        """Formation ids whose start we took."""
        self._start_for: set[int] = set()
        """A start heard while waiting on that formation: the next step ends the wait."""
        self._releases_used: set[tuple[int, int]] = set()
        """(system, seq) of the dock reports that ended one of our holds: each ends one."""
        self.last_partner = 0
        """The boat of the last dock (a NAV_SEPARATE separates from it)."""

    def report_of(self, seq: int) -> ChainReport | None:
        """What the step of item `seq` last reported, or None if it has not run."""
        if self._step is None or self._step.seq != seq:
            return None
        return self.report

    @property
    def docking(self) -> bool:
        """A dock is under way: the autopilot runs the visual servo's rate."""
        return self._step is not None and self._step.docking

    def reset(self) -> None:
        """The current item was set anew: its step starts again from nothing (a start
        heard for the item left behind is forgotten)."""
        self._step = None
        self.reason = None
        self._start_for.clear()

    def start_formation(self, formation_id: int, item: MissionItem | None, running: bool,
                        items: list[MissionItem]) -> StartAnswer:
        """The station's start of formation `formation_id` (see `StartAnswer`)."""
        waiting = (item is not None and item.command == chain.WAIT_FORMATION_START
                   and int(item.param1) == formation_id)
        if waiting and running:
            self._start_for.add(formation_id)
            self._released.add(formation_id)
            return StartAnswer.ACCEPTED
        if formation_id in self._released:
            return StartAnswer.ACCEPTED  # a copy of a start taken (broadcast, then addressed)
        if waiting or any(i.command == chain.WAIT_FORMATION_START
                          and int(i.param1) == formation_id for i in items):
            return StartAnswer.NOT_YET
        return StartAnswer.NOT_OURS

    # ----------------------------------------------------------------- steps
    def run(self, item: MissionItem, now_s: float, lat: float, lon: float,
            default_radius_m: float) -> tuple[NavTarget | DockOrder, StepStatus]:
        step = self._step
        if step is None or step.seq != item.seq:
            step = self._step = _Step(item.seq, now_s, keep_at=(lat, lon),
                                      heading_rad=self.ctx.heading_rad())
            self.reason = None
        else:
            dt = now_s - step.last_s
            step.resumed = dt > PAUSE_GAP_S
            step.active_s += 0.0 if step.resumed else max(0.0, dt)
            step.last_s = now_s
        cfg = self.ctx.config()
        cmd = item.command
        if cmd == chain.WAIT_FORMATION_START:
            out = self._wait_start(item, step, default_radius_m)
        elif cmd in DOCK_COMMANDS:
            out = self._dock(item, step, now_s, lat, lon, default_radius_m, cfg)
        elif cmd == chain.NAV_SEPARATE:
            out = self._separate(item, step, now_s, lat, lon, default_radius_m, cfg)
        else:
            out = self._hold(item, step, now_s, default_radius_m, cfg)
        self.report = step.report
        if out[1] is StepStatus.FAILED:
            step.docking = False
            self.report = ChainReport(ChainState.FAILED, step.report.partner)
        return out

    def _keep(self, step: _Step, radius_m: float) -> NavTarget:
        assert step.keep_at is not None
        return NavTarget(step.keep_at[0], step.keep_at[1], radius_m, loiter=True)

    def _fail(self, step: _Step, reason: str, radius_m: float) -> tuple[NavTarget, StepStatus]:
        self.reason = reason
        return self._keep(step, radius_m), StepStatus.FAILED

    def _timed_out(self, timeout_s: float, step: _Step) -> bool:
        return math.isfinite(timeout_s) and timeout_s > 0 and step.active_s >= timeout_s

    def _wait_start(self, item: MissionItem, step: _Step,
                    radius_m: float) -> tuple[NavTarget, StepStatus]:
        formation = int(item.param1)
        step.report = ChainReport(ChainState.WAITING_START)
        if formation in self._start_for:
            self._start_for.discard(formation)
            return self._keep(step, radius_m), StepStatus.DONE
        if self._timed_out(item.param2, step):
            return self._fail(step, f"no start of formation {formation} in "
                                    f"{item.param2:g} s", radius_m)
        return self._keep(step, radius_m), StepStatus.RUNNING

    def _fresh(self, status: PeerStatus | None, now_s: float,
               cfg: ChainConfig) -> PeerStatus | None:
        if status is None or now_s - status.heard_s > cfg.stale_s:
            return None
        return status

    def _dock(self, item: MissionItem, step: _Step, now_s: float, lat: float, lon: float,
              radius_m: float, cfg: ChainConfig) -> tuple[NavTarget | DockOrder, StepStatus]:
        partner = int(item.param1)
        closing = item.command == chain.NAV_CLOSE_RING
        if not step.cleared:
            # First step of the item: wait clear of the target (where she is, or pushed
            # out to CHAIN_CLEAR_M from where the target says it is).
            step.keep_at = self._clear_of(partner, lat, lon, cfg.clear_m)
            step.cleared = True
        if step.latched_at_s is not None:
            step.report = ChainReport(ChainState.RING_CLOSED if closing else ChainState.LATCHED,
                                      partner, 100)
            keep = NavTarget(lat, lon, radius_m, loiter=True) if step.keep_at is None \
                else self._keep(step, radius_m)
            if now_s - step.latched_at_s >= cfg.latch_s:
                self.last_partner = partner
                return keep, StepStatus.DONE
            return keep, StepStatus.RUNNING
        timeout_s = item.param2 if item.param2 > 0 else math.inf
        if self._timed_out(timeout_s, step):
            return self._fail(step, f"dock with {partner}: no contact in {timeout_s:g} s",
                              radius_m)
        me = self.ctx.system_id()
        if not step.docking:
            target = self._fresh(self.ctx.peers.status(partner), now_s, cfg)
            ready = (target is not None and target.state == ChainState.HOLDING_TARGET
                     and target.partner in (0, me))
            step.report = ChainReport(ChainState.DOCK_APPROACH, partner, 0)
            if not ready:
                return self._keep(step, radius_m), StepStatus.RUNNING
            step.docking = True
        new_dock = step.order == 0 or step.resumed
        if step.resumed and step.lined_up:
            _restart_line_up(step)  # a pause: she may have drifted out of line
        if not step.lined_up:
            if (goal := self._lining_up(item, step, now_s, lat, lon, cfg)) is not None:
                return goal, StepStatus.RUNNING
            new_dock = True  # a fresh DockLoop from where the line-up ends
        if new_dock:
            self._orders += 1
            step.order = self._orders
        report = self.ctx.dock()
        if report is not None and report.order == step.order:
            if report.end is not None:
                if report.end.success:
                    step.docking = False
                    step.latched_at_s = now_s
                    step.keep_at = (lat, lon)
                    step.report = ChainReport(
                        ChainState.RING_CLOSED if closing else ChainState.LATCHED, partner, 100)
                    return self._keep(step, radius_m), StepStatus.RUNNING
                reason = report.end.reason.removeprefix("Dock: ")
                step.attempts += 1
                if step.attempts >= cfg.dock_tries or timeout_s - step.active_s < RETRY_MIN_S:
                    return self._fail(step, f"dock with {partner}: {reason}", radius_m)
                self._orders += 1  # aborted (target lost): again from loop B, in the time left
                step.order = self._orders
                _restart_line_up(step)  # first lined up again, if she is out of line
                if (goal := self._lining_up(item, step, now_s, lat, lon, cfg)) is not None:
                    return goal, StepStatus.RUNNING
            state = ChainState.DOCK_SERVO if report.servoing else ChainState.DOCK_APPROACH
            step.report = ChainReport(state, partner,
                                      max(report.progress, step.lineup_progress))
        left_s = timeout_s - step.active_s
        return DockOrder(partner, left_s, step.order), StepStatus.RUNNING

    def _lining_up(self, item: MissionItem, step: _Step, now_s: float, lat: float,
                   lon: float, cfg: ChainConfig) -> NavTarget | None:
        """The line-up leg to drive, reported as the dock's approach; None once she is
        lined up (marked so), and the dock goes on."""
        goal = self._line_up(item, step, now_s, lat, lon, cfg)
        if goal is None:
            step.lined_up = True
            return None
        step.report = ChainReport(ChainState.DOCK_APPROACH, int(item.param1),
                                  self._lineup_progress(step))
        return goal

    def _line_up(self, item: MissionItem, step: _Step, now_s: float, lat: float, lon: float,
                 cfg: ChainConfig) -> NavTarget | None:
        """Where to drive before docking on the target's side p3, or None to dock now.

        Loop B steers straight at the target's reported position, so it arrives on
        whichever side of her it came from; the latch and the marker are on one side
        (the stern). So first the point CHAIN_LINEUP_M off that side of her, placed from
        her own latest report of position and heading (GLOBAL_POSITION_INT hdg) and
        drawn afresh from each (a target that has just begun to hold is still turning),
        by way of the corners of `ROUND_CLEAR_M` on the docker's side when the straight
        way passes nearer her. In a current the plan holds the target facing upstream,
        so this is the docker coming up against the current over her transom. None
        (straight in, as before) for side ANY, CHAIN_LINEUP_M 0, or a target that has
        not reported a heading before the line-up began; once it has, a report that
        goes stale or loses its heading keeps the last leg until the next good one."""
        side = int(item.param3) if math.isfinite(item.param3) else chain.APPROACH_SIDE_ANY
        offset = {chain.APPROACH_SIDE_STERN: math.pi,
                  chain.APPROACH_SIDE_PORT: -math.pi / 2,
                  chain.APPROACH_SIDE_STARBOARD: math.pi / 2}.get(side)
        if offset is None or not cfg.lineup_m > 0:
            return None
        fix = self.ctx.partners.position(int(item.param1))
        if fix is None or fix.heading_deg is None or fix.age_s(now_s) > LINEUP_STALE_S:
            return None if step.lineup_goal is None else self._lineup_leg(step.lineup_goal, cfg)
        target = LocalFrame(fix.lat_deg, fix.lon_deg)
        an, ae = math.cos(math.radians(fix.heading_deg) + offset), \
            math.sin(math.radians(fix.heading_deg) + offset)  # from her towards the side
        mn, me = target.to_ne_m(lat, lon)
        here = (mn * an + me * ae, me * an - mn * ae)  # (along, across) that line
        length = cfg.lineup_m
        step.lineup_left_m = math.hypot(here[0] - length, here[1])
        if step.lineup_left_m <= LINEUP_REACHED_M or (
                here[0] > 0 and abs(here[1]) <= max(LINEUP_REACHED_M, LINEUP_CONE * here[0])):
            return None
        clear = min(ROUND_CLEAR_M, max(length - LINEUP_REACHED_M, HULLS_M))
        if step.round_side == 0 or here[1] * step.round_side < -clear:
            step.round_side = 1 if here[1] >= 0 else -1  # chosen once; again only when
            step.round_leg = None                          # she is well on the other side
        corner = clear + LINEUP_REACHED_M  # a corner counts as reached a metre short
        legs = ((-corner, step.round_side * corner), (corner, step.round_side * corner),
                (length, 0.0))
        if step.round_leg is not None and _passes_m(here, legs[step.round_leg]) < clear - 1.0:
            step.round_leg = None  # her heading swung the leg through her: choose again
        if step.round_leg is None:
            step.round_leg = next((k for k in (2, 1) if _passes_m(here, legs[k]) >= clear), 0)
        while step.round_leg < 2 and (
                math.dist(here, legs[step.round_leg]) <= LINEUP_REACHED_M
                or _passes_m(here, legs[step.round_leg + 1]) >= clear):
            step.round_leg += 1
        along, across = legs[step.round_leg]
        goal = target.to_lat_lon(along * an - across * ae, along * ae + across * an)
        if step.lineup_goal is not None and distance_bearing(
                *step.lineup_goal, *goal)[0] < LINEUP_RELEG_M:
            goal = step.lineup_goal  # the same leg while her reports only jitter
        step.lineup_goal = goal
        return self._lineup_leg(goal, cfg)

    @staticmethod
    def _lineup_leg(goal: tuple[float, float], cfg: ChainConfig) -> NavTarget:
        # Not the approach speed: crossing the river's 0.3 m/s at the approach's 0.4 m/s
        # took 48 s to line up (seed 1), where docks had taken 37 s in all.
        return NavTarget(goal[0], goal[1], LINEUP_REACHED_M, loiter=False,
                         speed_m_s=cfg.lineup_m_s if cfg.lineup_m_s > 0 else None)

    def _lineup_progress(self, step: _Step) -> int:
        """The dock's approach progress while lining up: up to LINEUP_PROGRESS by the
        share of the way closed on the line-up point (the dock's own 0-24 follows, never
        below it)."""
        left_m = step.lineup_left_m
        if step.lineup_from_m is None:
            step.lineup_from_m = max(left_m, 1e-3)
        share = max(0.0, 1.0 - left_m / step.lineup_from_m)
        step.lineup_progress = max(step.lineup_progress, min(LINEUP_PROGRESS,
                                                             int(LINEUP_PROGRESS * share)))
        return step.lineup_progress

    def _clear_of(self, partner: int, lat: float, lon: float,
                  clear_m: float) -> tuple[float, float]:
        """Where she is, or the point `clear_m` from the partner's reported position on
        the line from it through her, when she is nearer than that."""
        fix = self.ctx.partners.position(partner)
        if fix is None:
            return lat, lon
        distance_m, bearing = distance_bearing(fix.lat_deg, fix.lon_deg, lat, lon)
        if distance_m >= clear_m:
            return lat, lon
        if distance_m < 0.1:  # on top of it: back off along her own stern
            bearing = self.ctx.heading_rad() + math.pi
        frame = LocalFrame(fix.lat_deg, fix.lon_deg)
        return frame.to_lat_lon(clear_m * math.cos(bearing), clear_m * math.sin(bearing))

    def _separate(self, item: MissionItem, step: _Step, now_s: float, lat: float,
                  lon: float, default_radius_m: float,
                  cfg: ChainConfig) -> tuple[NavTarget, StepStatus]:
        """Drive to the point at p2 until within p3 of it, or until she stops closing on
        it (less than CHAIN_STALL_M nearer in CHAIN_STALL_S of flown time). A stall is
        the boom running out, and fails, unless the partner's own reports put her well
        inside a boom of it: then the water holds her back (in a current the booms' drag
        can match the thrust: 9 N a 10 m boom at 0.3 m/s against about 20 N), and within
        CHAIN_HELD_M of the point that is as near as this water lets her, so the step
        is done and the next item goes on pushing for the point. Where she stops
        without knowing where the partner is, it fails as before: it cannot tell."""
        radius = item.param3 if item.param3 > 0 else default_radius_m
        speed = item.param2 if item.param2 > 0 else None
        target = NavTarget(item.lat_deg, item.lon_deg, radius, loiter=False, speed_m_s=speed)
        step.report = ChainReport(ChainState.SEPARATING, self.last_partner)
        distance_m, _ = distance_bearing(lat, lon, item.lat_deg, item.lon_deg)
        if distance_m <= radius:
            return target, StepStatus.DONE
        detour = self._detour(item, step, now_s, lat, lon, cfg)
        if detour is not None:
            target = NavTarget(*detour, DETOUR_REACHED_M, loiter=False, speed_m_s=speed)
        if distance_m <= step.best_m - cfg.stall_m or math.isinf(step.best_m):
            step.best_m, step.best_at_s = distance_m, step.active_s
        if step.active_s - step.best_at_s < cfg.stall_s:
            return target, StepStatus.RUNNING
        if self._boom_not_out(item, now_s, lat, lon, cfg):
            if distance_m <= cfg.held_m:
                self.notice = (f"held back {distance_m:.1f} m short of the separation "
                               "point, boom not out: going on")
                return target, StepStatus.DONE
            step.keep_at = (lat, lon)
            return self._fail(step, f"held back {distance_m:.1f} m short of the "
                                    "separation point", default_radius_m)
        step.keep_at = (lat, lon)
        return self._fail(step, f"boom out: stuck {distance_m:.1f} m short of the "
                                "separation point", default_radius_m)

    def _detour(self, item: MissionItem, step: _Step, now_s: float, lat: float, lon: float,
                cfg: ChainConfig) -> tuple[float, float] | None:
        """Where to steer first when the partner lies across the way to the point.

        The docker latches bow to her target's stern. Where the target held a heading
        that showed her stern to the docker's station, she lay astern of the separating
        boat, out of her way, unless the current had swung her round (river seed 3:
        9.7 m short, stalled on her hull). Where she holds facing upstream, as the plan
        has it in a current, she lies ahead of the docker at the latch, and the way to
        a station across the current runs past her bow. A boat that drives into her
        hull only stalls there. Decided once, on the first turn that has it, from the
        partner's own reported position (younger than CHAIN_STALE_S): pass her on the
        side the way already passes, by a point PASS_CLEAR_M to that side of her as
        she is now (placed from each report: a target released from her hold drives to
        her own point, and a point fixed where she had been sent the separating boat
        into her, river seeds 8 and 11), given up once she is abeam or astern."""
        fix = self._left_partner(now_s, cfg)
        if fix is None or (step.detour is None and step.detour_checked):
            return None
        here = LocalFrame(lat, lon)
        pn, pe = here.to_ne_m(item.lat_deg, item.lon_deg)
        qn, qe = here.to_ne_m(fix.lat_deg, fix.lon_deg)
        length = math.hypot(pn, pe)
        if length < 0.1:
            step.detour, step.detour_checked = None, True
            return None
        un, ue = pn / length, pe / length
        along = qn * un + qe * ue
        across = qe * un - qn * ue  # the partner's offset to the right of the way
        if not step.detour_checked:
            step.detour_checked = True
            if 0.0 < along < length and abs(across) < PASS_CLEAR_M:
                side = -1.0 if across >= 0 else 1.0  # pass her on the other side
                step.detour = (-side * PASS_CLEAR_M * ue, side * PASS_CLEAR_M * un)
        if step.detour is None:
            return None
        dn, de = qn + step.detour[0], qe + step.detour[1]
        if along <= 0.0 or math.hypot(dn, de) <= DETOUR_REACHED_M:
            step.detour = None  # past her: straight on for the point
            return None
        return here.to_lat_lon(dn, de)

    def _left_partner(self, now_s: float, cfg: ChainConfig) -> PartnerFix | None:
        """The fresh (CHAIN_STALE_S) position report of the boat a separation leaves."""
        fix = self.ctx.partners.position(self.last_partner) if self.last_partner else None
        return None if fix is None or fix.age_s(now_s) > cfg.stale_s else fix

    def _boom_not_out(self, item: MissionItem, now_s: float, lat: float, lon: float,
                      cfg: ChainConfig) -> bool:
        """The partner she separates from reports a position well inside the boom's
        length (p1) of her: the boom is surely not what stops her."""
        fix = self._left_partner(now_s, cfg)
        if fix is None or not (math.isfinite(item.param1) and item.param1 > 0):
            return False
        apart_m, _ = distance_bearing(lat, lon, fix.lat_deg, fix.lon_deg)
        return apart_m < BOOM_OUT_SHARE * item.param1

    def _hold(self, item: MissionItem, step: _Step, now_s: float, radius_m: float,
              cfg: ChainConfig) -> tuple[NavTarget, StepStatus]:
        """Keep station on the point, heading p4 (NaN: the heading she arrived with),
        until the partner (p1, 0 any) reports it latched onto us."""
        partner = int(item.param1)
        heading = step.heading_rad if math.isnan(item.param4) else math.radians(item.param4)
        target = NavTarget(item.lat_deg, item.lon_deg, radius_m, loiter=True,
                           heading_rad=heading)
        step.report = ChainReport(ChainState.HOLDING_TARGET, partner)
        me = self.ctx.system_id()
        peers = [self.ctx.peers.status(partner)] if partner else self.ctx.peers.all()
        for peer in peers:
            peer = self._fresh(peer, now_s, cfg)
            if peer is None or peer.state not in RELEASING or peer.partner != me:
                continue
            key = (peer.system_id, peer.seq)
            if key in self._releases_used:
                continue  # the dock that ended an earlier hold (N = 2: the same docker)
            self._releases_used.add(key)
            self.last_partner = peer.system_id  # the boat her next NAV_SEPARATE leaves
            return target, StepStatus.DONE
        if self._timed_out(item.param2, step):
            step.keep_at = (item.lat_deg, item.lon_deg)
            return self._fail(step, f"system {partner or 'any'} did not dock in "
                                    f"{item.param2:g} s", radius_m)
        return target, StepStatus.RUNNING


def _restart_line_up(step: _Step) -> None:
    """A dock that starts again (aborted, or resumed after a pause) lines up afresh."""
    step.lined_up = False
    step.round_side, step.round_leg, step.lineup_goal = 0, None, None
    step.lineup_from_m, step.lineup_progress = None, 0


def _passes_m(start: tuple[float, float], end: tuple[float, float]) -> float:
    """How near the straight way from `start` to `end` comes to the origin (metres)."""
    (an, ae), (bn, be) = start, end
    dn, de = bn - an, be - ae
    length2 = dn * dn + de * de
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, -(an * dn + ae * de) / length2))
    return math.hypot(an + t * dn, ae + t * de)
