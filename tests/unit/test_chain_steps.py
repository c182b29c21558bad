"""The chain-formation steps in the mission executor, against hand-made partner reports.

No vehicle, no simulator: the executor is told positions, time, the other boats'
CORRAL_CHAIN_STATUS and how the dock it ordered is going, as the autopilot would tell
it; what it answers is judged against hand calculations in a local frame.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from companion.chain_steps import (
    DEFAULT_CONFIG,
    PARAMS,
    ROUND_CLEAR_M,
    ChainConfig,
    ChainContext,
    ChainState,
    ChainSteps,
    DockOrder,
    DockReport,
    PeerChain,
    PeerStatus,
    StartAnswer,
)
from companion.docking.dock_mode import DockEnd
from companion.docking.partners import Partners
from companion.geo import LocalFrame
from companion.mission_executor import (
    CurrentChanged,
    ItemReached,
    MissionExecutor,
    MissionFailed,
    NavTarget,
    StepNotice,
)
from mission import chain
from mission.items import NAV_LOITER_UNLIM, MissionItem

FRAME = LocalFrame(30.0, -96.0)
HOME = FRAME.to_lat_lon(0.0, 0.0)
ME, TARGET, DOCKER = 2, 1, 3
RADIUS_M = 2.0
G = 6  # MAV_FRAME_GLOBAL_INT


def at(north: float, east: float) -> tuple[float, float]:
    return FRAME.to_lat_lon(north, east)


def ne(target: NavTarget) -> tuple[float, float]:
    return FRAME.to_ne_m(target.lat_deg, target.lon_deg)


def chain_item(seq: int, command: int, p1: float = 0.0, p2: float = 0.0, p3: float = 0.0,
               p4: float = 0.0, north: float | None = None, east: float = 0.0) -> MissionItem:
    x = y = 0
    frame = 2  # MAV_FRAME_MISSION
    if north is not None:
        lat, lon = at(north, east)
        x, y, frame = round(lat * 1e7), round(lon * 1e7), G
    return MissionItem(seq, frame, command, 0, 1, p1, p2, p3, p4, x, y, 0.0)


class Fleet:
    """What the autopilot would tell the chain steps: hand-set, step by step."""

    def __init__(self, heading_rad: float = 0.0) -> None:
        self.peers = PeerChain()
        self.partners = Partners()
        self.heading_rad = heading_rad
        self.dock: DockReport | None = None
        self.steps = ChainSteps(ChainContext(lambda: ME, lambda: self.heading_rad, self.peers,
                                             self.partners, lambda: self.dock))

    def says(self, system_id: int, state: int, partner: int, now_s: float,
             seq: int = 4, command: int = chain.NAV_DOCK) -> None:
        self.peers.heard(PeerStatus(system_id, 1, seq, command, int(state), partner, 0, now_s))

    def executor(self, items: list[MissionItem]) -> MissionExecutor:
        return MissionExecutor(items, chain=self.steps)


def run(ex: MissionExecutor, t: float, north: float, east: float = 0.0):
    return ex.step(t, *at(north, east), HOME, RADIUS_M)


def failures(events: list) -> list[MissionFailed]:
    return [e for e in events if isinstance(e, MissionFailed)]


# ------------------------------------------------------------ formation start
def test_a_boat_waits_in_place_until_the_start_of_its_own_formation() -> None:
    fleet = Fleet()
    wait = chain_item(0, chain.WAIT_FORMATION_START, 7)
    ex = fleet.executor([wait, chain_item(1, NAV_LOITER_UNLIM, north=30)])
    target, events = run(ex, 0.0, 10, 5)
    assert target.loiter and ne(target) == pytest.approx((10, 5), abs=0.01) and events == []
    assert fleet.steps.report.state == ChainState.WAITING_START
    # Another formation's start is not ours; ours while paused is "not now".
    assert fleet.steps.start_formation(3, wait, True, ex.items) is StartAnswer.NOT_OURS
    assert fleet.steps.start_formation(7, wait, False, ex.items) is StartAnswer.NOT_YET
    for t in (0.5, 1.0, 1.5):  # drifted a metre: station is kept where the wait began
        target, events = run(ex, t, 11, 5)
        assert ne(target) == pytest.approx((10, 5), abs=0.01) and events == []
    assert fleet.steps.start_formation(7, wait, True, ex.items) is StartAnswer.ACCEPTED
    _, events = run(ex, 2.0, 11, 5)
    assert ItemReached(0) in events and CurrentChanged(1) in events
    # The station's second copy (addressed after the broadcast) is not an error.
    assert fleet.steps.start_formation(7, None, True, ex.items) is StartAnswer.ACCEPTED


def test_a_start_before_the_boat_reaches_its_wait_is_not_yet() -> None:
    fleet = Fleet()
    items = [chain_item(0, NAV_LOITER_UNLIM, north=30),
             chain_item(1, chain.WAIT_FORMATION_START, 1)]
    assert fleet.steps.start_formation(1, items[0], True, items) is StartAnswer.NOT_YET


def test_the_wait_times_out_on_flown_time_not_on_a_pause() -> None:
    fleet = Fleet()
    ex = fleet.executor([chain_item(0, chain.WAIT_FORMATION_START, 1, 10)])
    for k in range(11):  # 0 .. 5 s flown
        _, events = run(ex, k * 0.5, 0)
        assert not failures(events)
    # HOLD for a minute (the executor is not stepped), then AUTO again.
    for k in range(9):  # 60 .. 64 s: 4 s more flown, 9 in all
        _, events = run(ex, 60.0 + k * 0.5, 0)
        assert not failures(events), k
    _, events = run(ex, 64.5, 0)
    _, events = run(ex, 65.0, 0)
    assert failures(events) == [MissionFailed(0, "no start of formation 1 in 10 s")]
    assert ex.failed and fleet.steps.report.state == ChainState.FAILED


# ----------------------------------------------------------------------- dock
def dock_mission(timeout_s: float = 300.0) -> list[MissionItem]:
    return [chain_item(0, chain.NAV_DOCK, TARGET, timeout_s, north=0),
            chain_item(1, chain.NAV_SEPARATE, 20, 0.3, 0, north=20)]


def test_a_docker_waits_clear_of_its_target_until_it_holds_for_us() -> None:
    fleet = Fleet()
    fleet.partners.heard(TARGET, *at(0, 0), 0.0)
    ex = fleet.executor(dock_mission())
    # She starts 2 m north of the target: she keeps station 6 m (CHAIN_CLEAR_M) north of it.
    target, _ = run(ex, 0.0, 2.0)
    assert isinstance(target, NavTarget) and target.loiter
    assert ne(target) == pytest.approx((DEFAULT_CONFIG.clear_m, 0.0), abs=0.01)
    assert fleet.steps.report.state == ChainState.DOCK_APPROACH
    assert fleet.steps.report.partner == TARGET
    for t, state, partner, heard in ((0.5, ChainState.SEPARATING, 0, 0.5),
                                     (1.0, ChainState.HOLDING_TARGET, DOCKER, 1.0),
                                     (12.0, ChainState.HOLDING_TARGET, ME, 1.0)):  # stale
        fleet.says(TARGET, state, partner, heard)
        target, _ = run(ex, t, 2.0)
        assert isinstance(target, NavTarget), (state, partner)
    fleet.says(TARGET, ChainState.HOLDING_TARGET, 0, 12.5)  # 0: anyone may dock
    order, _ = run(ex, 12.5, 2.0)
    # What is left of p2: 1.5 s flown (0 to 1, then 12 to 12.5; the gap was a pause).
    assert order == DockOrder(TARGET, 300.0 - 1.5, order.order)
    assert fleet.steps.docking


def test_a_dock_reports_its_loops_latches_then_moves_on() -> None:
    fleet = Fleet()
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor(dock_mission())
    order, _ = run(ex, 0.0, 10)
    assert isinstance(order, DockOrder)
    fleet.dock = DockReport(order.order, 12, False, None)
    again, _ = run(ex, 0.5, 8)
    assert again == DockOrder(TARGET, 299.5, order.order)  # the same dock goes on
    assert (fleet.steps.report.state, fleet.steps.report.progress) == (ChainState.DOCK_APPROACH, 12)
    fleet.dock = DockReport(order.order, 60, True, None)
    run(ex, 1.0, 3)
    assert (fleet.steps.report.state, fleet.steps.report.progress) == (ChainState.DOCK_SERVO, 60)
    fleet.dock = DockReport(order.order, 100, True, DockEnd(True, "Dock: contact", 1.5))
    target, events = run(ex, 1.5, 1)
    assert target.loiter and ne(target) == pytest.approx((1, 0), abs=0.01)  # where she touched
    assert fleet.steps.report.state == ChainState.LATCHED and events == []
    _, events = run(ex, 3.0, 1)  # LATCHED is said for CHAIN_LATCH_S (2 s) first
    assert events == []
    target, events = run(ex, 3.5, 1)
    assert ItemReached(0) in events and CurrentChanged(1) in events
    # Separating from the boat it docked with, at the item's speed.
    assert fleet.steps.report.state == ChainState.SEPARATING
    assert fleet.steps.report.partner == TARGET
    assert target.speed_m_s == 0.3 and not target.loiter


def test_closing_the_ring_reports_ring_closed() -> None:
    fleet = Fleet()
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor([chain_item(0, chain.NAV_CLOSE_RING, TARGET, 0, north=0)])
    order, _ = run(ex, 0.0, 5)
    assert order.timeout_s == math.inf  # p2 = 0: never gives up
    fleet.dock = DockReport(order.order, 100, True, DockEnd(True, "Dock: contact", 0.5))
    run(ex, 0.5, 1)
    assert fleet.steps.report.state == ChainState.RING_CLOSED


def test_a_dock_that_keeps_losing_its_target_fails_and_keeps_station_where_it_waited(
        ) -> None:
    fleet = Fleet()
    fleet.partners.heard(TARGET, *at(0, 0), 0.0)
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor(dock_mission())
    first, _ = run(ex, 0.0, 15, 3)
    order = first
    # CHAIN_DOCK_TRIES (3) docks abort: the first two are started again from loop B ...
    for k in range(DEFAULT_CONFIG.dock_tries - 1):
        fleet.dock = DockReport(order.order, 40, True,
                                DockEnd(False, "Dock: target 1 lost", 0.5 * (k + 1)))
        again, events = run(ex, 0.5 * (k + 1), 1.5)
        assert events == [] and isinstance(again, DockOrder) and again.order > order.order
        assert again.timeout_s == pytest.approx(300 - 0.5 * (k + 1))
        order = again
    # ... the third fails the mission.
    fleet.dock = DockReport(order.order, 40, True, DockEnd(False, "Dock: target 1 lost", 1.5))
    target, events = run(ex, 1.5, 1.5)
    assert failures(events) == [MissionFailed(0, "dock with 1: target 1 lost")]
    assert target.loiter and ne(target) == pytest.approx((15, 3), abs=0.01)
    assert fleet.steps.report.state == ChainState.FAILED and not fleet.steps.docking
    target, events = run(ex, 2.0, 1.6)  # stays failed, on the item, clear of the target
    assert events == [] and ex.current == 0 and ne(target) == pytest.approx((15, 3), abs=0.01)
    ex.set_current(0)  # MISSION_START / DO_SET_MISSION_CURRENT: try again
    again, _ = run(ex, 2.5, 1.6)
    assert ex.failed is None and isinstance(again, DockOrder) and again.order > order.order


def test_a_dock_lost_at_the_end_of_its_timeout_is_not_tried_again() -> None:
    fleet = Fleet()
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor(dock_mission(timeout_s=2.0))
    order, _ = run(ex, 0.0, 5)
    for t in (0.5, 1.0):
        order, _ = run(ex, t, 5)
    fleet.dock = DockReport(order.order, 40, True, DockEnd(False, "Dock: target 1 lost", 1.5))
    _, events = run(ex, 1.5, 5)  # 0.5 s left: not enough for another dock
    assert failures(events) == [MissionFailed(0, "dock with 1: target 1 lost")]


def test_a_dock_times_out_without_contact() -> None:
    fleet = Fleet()
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor(dock_mission(timeout_s=5.0))
    for k in range(10):
        target, events = run(ex, k * 0.5, 5)
        assert isinstance(target, DockOrder) and not failures(events)
    _, events = run(ex, 5.0, 5)
    assert failures(events) == [MissionFailed(0, "dock with 1: no contact in 5 s")]


def test_a_paused_dock_starts_afresh_on_resume() -> None:
    fleet = Fleet()
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor(dock_mission(timeout_s=20.0))
    first, _ = run(ex, 0.0, 8)
    fleet.dock = DockReport(first.order, 30, True, None)
    run(ex, 0.5, 7)
    resumed, _ = run(ex, 300.0, 7)  # five minutes in HOLD
    assert resumed.order != first.order and resumed.timeout_s == pytest.approx(19.5)


# ------------------------------------------------------------------- separate
def test_separation_ends_at_the_point_and_fails_when_the_boom_stops_her() -> None:
    fleet = Fleet()
    sep = chain_item(0, chain.NAV_SEPARATE, 20, 0.3, 1.5, north=20)
    ex = fleet.executor([sep, chain_item(1, NAV_LOITER_UNLIM, north=20)])
    target, _ = run(ex, 0.0, 0)
    assert target.radius_m == 1.5 and target.speed_m_s == 0.3
    _, events = run(ex, 1.0, 18.6)
    assert ItemReached(0) in events

    fleet = Fleet()
    ex = fleet.executor([sep])
    # 0.3 m/s for 40 s (12 m), then 0.05 m/s for 60 s (1.5 m per CHAIN_STALL_S: still
    # progress), then the boom is taut at 15 m and she creeps 1 cm/s at most.
    stall_s, stall_m = DEFAULT_CONFIG.stall_s, DEFAULT_CONFIG.stall_m
    assert (stall_s, stall_m) == (30.0, 1.0)

    def north_at(t: float) -> float:
        if t <= 40:
            return 0.3 * t
        if t <= 100:
            return 12 + 0.05 * (t - 40)
        return 15 + 0.01 * (t - 100)

    t, events = 0.0, []
    while not events:
        events = run(ex, t, north_at(t))[1]
        t += 0.5
        assert t < 300
    t_fail = t - 0.5
    assert failures(events) == [MissionFailed(0, events[0].reason)]
    assert events[0].reason == (f"boom out: stuck {20 - north_at(t_fail):.1f} m short of "
                                "the separation point")
    # Her last metre's progress came at most 1 m / 0.05 m/s = 20 s before she stopped at
    # 100 s: so the fail is due at 100 + 30 s at the latest, 100 + 30 - 20 s at the soonest.
    assert 100 + stall_s - 20 - 0.5 <= t_fail <= 100 + stall_s + 0.5


def stall_separation(fleet: Fleet, items: list[MissionItem], stop_north: float,
                     partner_north: float | None) -> tuple[float, list]:
    """Fly `items` (a NAV_SEPARATE first) north at 0.3 m/s until she stops dead at
    `stop_north`; the partner she left reports itself at `partner_north` (None: never).
    Returns when the executor first says something after the stop, with what it said."""
    if partner_north is not None:
        fleet.partners.heard(TARGET, *at(partner_north, 0), 0.0)
    fleet.steps.last_partner = TARGET
    ex = fleet.executor(items)
    t = 0.0
    while True:
        if partner_north is not None:
            fleet.partners.heard(TARGET, *at(partner_north, 0), t)
        events = run(ex, t, min(0.3 * t, stop_north))[1]
        if events and 0.3 * t >= stop_north:
            return t, events
        t += 0.5
        assert t < 300


def test_a_separation_held_back_by_the_current_near_its_point_is_done_with_a_notice() -> None:
    """The closer of the river ring (seed 11): her two booms' drag stopped her 2.8 m short
    of her station while the boat she left was 4.5 m off, well inside a 10 m boom."""
    fleet = Fleet()
    items = [chain_item(0, chain.NAV_SEPARATE, 20, 0.3, 1.5, north=20),
             chain_item(1, NAV_LOITER_UNLIM, north=20)]
    t, events = stall_separation(fleet, items, 17.0, partner_north=0.0)  # 17 m < 0.9 x 20
    # Her last metre's progress was at most 1 m / 0.3 m/s before she stopped.
    stop_s, stall_s = 17.0 / 0.3, DEFAULT_CONFIG.stall_s
    assert stop_s - 1 / 0.3 + stall_s - 0.5 <= t <= stop_s + stall_s + 0.5
    assert not failures(events)
    assert StepNotice(0, "held back 3.0 m short of the separation point, boom not out: "
                         "going on") in events
    assert ItemReached(0) in events and CurrentChanged(1) in events


def test_a_separation_held_back_far_from_its_point_fails_saying_so() -> None:
    fleet = Fleet()
    items = [chain_item(0, chain.NAV_SEPARATE, 20, 0.3, 1.5, north=20)]
    _, events = stall_separation(fleet, items, 10.0, partner_north=0.0)
    assert failures(events) == [MissionFailed(0, "held back 10.0 m short of the separation "
                                                 "point")]


@pytest.mark.parametrize("partner_north", [0.0, None])
def test_a_stall_with_the_boom_maybe_out_fails_as_boom_out(partner_north) -> None:
    """19 m from the partner on a 20 m boom may be the boom run out; a partner never
    heard from cannot say it is not: both fail, however near the point."""
    fleet = Fleet()
    items = [chain_item(0, chain.NAV_SEPARATE, 20, 0.3, 1.5, north=22)]
    _, events = stall_separation(fleet, items, 19.0, partner_north=partner_north)
    assert failures(events) == [MissionFailed(0, "boom out: stuck 3.0 m short of the "
                                                 "separation point")]


@pytest.mark.parametrize("boom_m", [0.0, math.nan, math.inf])
def test_without_a_boom_length_a_stall_cannot_be_held_back(boom_m) -> None:
    """p1 0 ("do not check"), NaN or inf says nothing of the boom: the old failure."""
    fleet = Fleet()
    items = [chain_item(0, chain.NAV_SEPARATE, boom_m, 0.3, 1.5, north=20)]
    _, events = stall_separation(fleet, items, 17.0, partner_north=0.0)
    assert failures(events) == [MissionFailed(0, "boom out: stuck 3.0 m short of the "
                                                 "separation point")]


def test_a_separation_goes_round_a_partner_lying_across_her_way() -> None:
    """River seed 3: the current had swung the target round, so after the dock she lay
    between the docker and its separation point, and the docker stalled on her hull."""
    fleet = Fleet()
    fleet.steps.last_partner = TARGET
    fleet.partners.heard(TARGET, *at(1.5, 0.0), 0.0)  # 1.5 m ahead, 0.3 m to her left
    ex = fleet.executor([chain_item(0, chain.NAV_SEPARATE, 10, 0.3, 1.0, north=10,
                                    east=0.3)])
    target, _ = run(ex, 0.0, 0.0, 0.3)
    assert ne(target) == pytest.approx((1.5, 0.0 + 2.0), abs=0.01)  # 2 m to her right
    assert target.speed_m_s == 0.3 and not target.loiter
    target, _ = run(ex, 0.5, 0.8, 1.0)  # still short of abeam: the detour holds
    assert ne(target) == pytest.approx((1.5, 2.0), abs=0.01)
    target, _ = run(ex, 1.0, 2.2, 1.9)  # past abeam: straight for the point
    assert ne(target) == pytest.approx((10.0, 0.3), abs=0.01)
    target, _ = run(ex, 1.5, 1.6, 1.9)  # and once given up, for good
    assert ne(target) == pytest.approx((10.0, 0.3), abs=0.01)


def test_the_way_round_a_partner_moves_with_her() -> None:
    """River seeds 8 and 11: released from her hold, the partner drove 2 m to her own
    point, onto the point the separating boat was passing her by; it stalled on her."""
    fleet = Fleet()
    fleet.steps.last_partner = TARGET
    fleet.partners.heard(TARGET, *at(1.5, 0.0), 0.0)
    ex = fleet.executor([chain_item(0, chain.NAV_SEPARATE, 10, 0.3, 1.0, north=10,
                                    east=0.3)])
    target, _ = run(ex, 0.0, 0.0, 0.3)
    assert ne(target) == pytest.approx((1.5, 2.0), abs=0.01)
    fleet.partners.heard(TARGET, *at(1.5, 1.8), 0.5)  # she moved 1.8 m east
    target, _ = run(ex, 0.5, 0.5, 0.9)
    assert ne(target) == pytest.approx((1.5, 3.8), abs=0.01)  # still 2 m to her right


@pytest.mark.parametrize("partner_ne", [(-1.0, 0.0), (3.0, 2.5), (12.0, 0.0)])
def test_a_partner_astern_aside_or_beyond_the_point_is_not_gone_round(partner_ne) -> None:
    fleet = Fleet()
    fleet.steps.last_partner = TARGET
    fleet.partners.heard(TARGET, *at(*partner_ne), 0.0)
    ex = fleet.executor([chain_item(0, chain.NAV_SEPARATE, 10, 0.3, 1.0, north=10)])
    target, _ = run(ex, 0.0, 0.0)
    assert ne(target) == pytest.approx((10.0, 0.0), abs=0.01)


def test_a_stale_partner_position_is_not_gone_round() -> None:
    fleet = Fleet()
    fleet.steps.last_partner = TARGET
    fleet.partners.heard(TARGET, *at(3.0, 0.0), 0.0)
    ex = fleet.executor([chain_item(0, chain.NAV_SEPARATE, 10, 0.3, 1.0, north=10)])
    target, _ = run(ex, DEFAULT_CONFIG.stale_s + 1.0, 0.0)
    assert ne(target) == pytest.approx((10.0, 0.0), abs=0.01)


def test_the_hold_docker_is_the_partner_her_next_separation_leaves() -> None:
    fleet = Fleet()
    ex = fleet.executor([chain_item(0, chain.NAV_HOLD_DOCK_TARGET, DOCKER, north=5),
                         chain_item(1, chain.NAV_SEPARATE, 20, 0.3, 1.5, north=20)])
    run(ex, 0.0, 5)
    fleet.says(DOCKER, ChainState.RING_CLOSED, ME, 0.5)
    run(ex, 0.5, 5)
    assert ex.current == 1 and fleet.steps.report.state == ChainState.SEPARATING
    assert fleet.steps.report.partner == DOCKER


# ----------------------------------------------------------------------- hold
def test_a_hold_keeps_a_heading_and_ends_when_its_docker_latches_for_us() -> None:
    fleet = Fleet(heading_rad=1.0)
    ex = fleet.executor([chain_item(0, chain.NAV_HOLD_DOCK_TARGET, DOCKER, 0, 0, math.nan,
                                    north=5), chain_item(1, NAV_LOITER_UNLIM, north=5)])
    target, _ = run(ex, 0.0, 5)
    assert target.loiter and target.heading_rad == 1.0  # the heading she arrived with
    fleet.heading_rad = 2.0
    assert fleet.steps.report.state == ChainState.HOLDING_TARGET
    assert fleet.steps.report.partner == DOCKER
    for state, partner, src in ((ChainState.DOCK_SERVO, ME, DOCKER),
                                (ChainState.LATCHED, 7, DOCKER),  # latched onto someone else
                                (ChainState.LATCHED, ME, 4)):  # not the docker we wait for
        fleet.says(src, state, partner, 1.0)
        target, events = run(ex, 1.0, 5)
        assert events == [] and target.heading_rad == 1.0, (state, partner, src)
    fleet.says(DOCKER, ChainState.LATCHED, ME, 1.5)
    _, events = run(ex, 1.5, 5)
    assert ItemReached(0) in events


def test_a_hold_takes_its_heading_from_param4() -> None:
    fleet = Fleet(heading_rad=1.0)
    ex = fleet.executor([chain_item(0, chain.NAV_HOLD_DOCK_TARGET, 0, 0, 0, 90, north=5)])
    target, _ = run(ex, 0.0, 5)
    assert target.heading_rad == pytest.approx(math.pi / 2)
    fleet.says(9, ChainState.RING_CLOSED, ME, 0.5)  # p1 = 0: anyone's latch ends it
    _, events = run(ex, 0.5, 5)
    assert ItemReached(0) in events


def test_two_boats_the_first_holds_twice_for_the_docks_and_the_ring() -> None:
    """N = 2: boat 0's hold(s_1) · hold(s_1); s_1's LATCHED ends the first only, and its
    RING_CLOSED the second."""
    fleet = Fleet()
    hold = [chain_item(s, chain.NAV_HOLD_DOCK_TARGET, DOCKER, 0, 0, math.nan, north=0)
            for s in (0, 1)]
    ex = fleet.executor([*hold, chain_item(2, NAV_LOITER_UNLIM, north=0)])
    run(ex, 0.0, 0)
    fleet.says(DOCKER, ChainState.LATCHED, ME, 0.5, seq=4)
    _, events = run(ex, 0.5, 0)
    assert ItemReached(0) in events and ex.current == 1
    for t in (1.0, 1.5, 2.0):  # the docker still says LATCHED (seq 4) for a while
        fleet.says(DOCKER, ChainState.LATCHED, ME, t, seq=4)
        _, events = run(ex, t, 0)
        assert events == [] and fleet.steps.report.state == ChainState.HOLDING_TARGET
    fleet.says(DOCKER, ChainState.RING_CLOSED, ME, 9.0, seq=6, command=chain.NAV_CLOSE_RING)
    _, events = run(ex, 2.5, 0)
    assert ItemReached(1) in events and ex.finished


def test_a_hold_times_out() -> None:
    fleet = Fleet()
    ex = fleet.executor([chain_item(0, chain.NAV_HOLD_DOCK_TARGET, DOCKER, 3, 0, math.nan,
                                    north=0)])
    events: list = []
    for k in range(8):
        events += [(k * 0.5, e) for e in run(ex, k * 0.5, 0)[1]]
    assert events == [(3.0, MissionFailed(0, "system 3 did not dock in 3 s"))]


def test_waiting_for_the_target_the_docker_holds_one_point_as_she_drifts() -> None:
    fleet = Fleet()
    ex = fleet.executor(dock_mission())
    target, _ = run(ex, 0.0, 10.0, 0.0)
    for k, drift_m in enumerate((0.5, 1.0, 2.0)):  # pushed east by a current
        again, _ = run(ex, 0.5 * (k + 1), 10.0, drift_m)
        assert again == target


def test_a_mission_run_again_waits_again_for_a_new_start() -> None:
    fleet = Fleet()
    wait = chain_item(0, chain.WAIT_FORMATION_START, 1)
    ex = fleet.executor([wait, chain_item(1, NAV_LOITER_UNLIM, north=0)])
    run(ex, 0.0, 0)
    assert fleet.steps.start_formation(1, wait, True, ex.items) is StartAnswer.ACCEPTED
    _, events = run(ex, 0.5, 0)
    assert ItemReached(0) in events
    ex.set_current(0)  # the station runs the mission again
    _, events = run(ex, 1.0, 0)
    assert events == [] and fleet.steps.report.state == ChainState.WAITING_START
    assert fleet.steps.start_formation(1, wait, True, ex.items) is StartAnswer.ACCEPTED
    _, events = run(ex, 1.5, 0)
    assert ItemReached(0) in events


# ------------------------------------------------------------------ line-up
def stern_dock() -> list[MissionItem]:
    return [chain_item(0, chain.NAV_DOCK, TARGET, 300, chain.APPROACH_SIDE_STERN, north=0),
            chain_item(1, chain.NAV_SEPARATE, 20, 0.3, 0, north=20)]


def holding_east(fleet: Fleet, t: float) -> None:
    """The target at the origin, facing east (upstream of a current to the west), holding
    for us: her stern, and the line-up point 4 m (CHAIN_LINEUP_M) off it, lie west."""
    fleet.partners.heard(TARGET, *at(0, 0), t, heading_deg=90.0)
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, t)


def test_a_stern_dock_lines_up_astern_of_the_target_first() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor(stern_dock())
    # From 6 m north of her the straight way to (0, -4) passes her 3.3 m off: straight there.
    goal, _ = run(ex, 0.0, 6, 0)
    assert isinstance(goal, NavTarget) and not goal.loiter
    assert goal.speed_m_s == DEFAULT_CONFIG.lineup_m_s  # not the approach speed
    assert ne(goal) == pytest.approx((0.0, -DEFAULT_CONFIG.lineup_m), abs=0.01)
    assert fleet.steps.report.state == ChainState.DOCK_APPROACH
    assert fleet.steps.report.progress == 0
    holding_east(fleet, 0.5)
    goal, _ = run(ex, 0.5, 2, -3)  # not yet within 1 m of it, nor in the cone astern
    assert isinstance(goal, NavTarget)
    # 2.2 m left of 7.2 m: 69 % of the line-up's share (12) of the approach's progress
    assert fleet.steps.report.progress == int(12 * (1 - math.hypot(2, 1) / math.hypot(6, 4)))
    holding_east(fleet, 1.0)
    order, _ = run(ex, 1.0, 0.6, -4.3)  # 0.7 m from the line-up point: dock from here
    assert isinstance(order, DockOrder) and order.partner == TARGET
    holding_east(fleet, 1.5)
    again, _ = run(ex, 1.5, 0.8, -3.0)  # the dock goes on as loop B brings her in
    assert again == DockOrder(TARGET, 298.5, order.order)


def test_a_docker_ahead_of_the_target_goes_round_her_to_line_up() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor(stern_dock())
    # 8 m east (ahead of her bow), 0.5 m north: the way west runs through her, and so
    # does the way to the aft corner (4, -4); so first the forward corner on her north
    # side, 4 m north and 4 m ahead of her centre (ROUND_CLEAR_M and a metre).
    goal, _ = run(ex, 0.0, 0.5, 8)
    assert ne(goal) == pytest.approx((4.0, 4.0), abs=0.01)
    holding_east(fleet, 0.5)
    goal, _ = run(ex, 0.5, 4.5, 3.3)  # within 1 m of it: the aft corner
    assert ne(goal) == pytest.approx((4.0, -4.0), abs=0.01)
    holding_east(fleet, 1.0)
    goal, _ = run(ex, 1.0, 3.4, -3.6)  # there: on to the line-up point
    assert ne(goal) == pytest.approx((0.0, -4.0), abs=0.01)


def test_the_way_round_follows_a_target_still_turning_to_her_hold_heading() -> None:
    fleet = Fleet()
    fleet.partners.heard(TARGET, *at(0, 0), 0.0, heading_deg=0.0)  # facing north, turning
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    ex = fleet.executor(stern_dock())
    goal, _ = run(ex, 0.0, 8, 0.5)  # ahead of her bow: her forward corner on the east
    assert ne(goal) == pytest.approx((4.0, 4.0), abs=0.01)
    holding_east(fleet, 0.5)  # now facing east, as she will hold: her stern is west
    goal, _ = run(ex, 0.5, 7.5, 0.5)  # abeam of her now, 3.4 m clear: straight there
    assert ne(goal) == pytest.approx((0.0, -4.0), abs=0.01)


def walk(fleet: Fleet, ex: MissionExecutor, north: float, east: float,
         heading_of=lambda k: 90.0, steps: int = 200, stride_m: float = 0.4):
    """The docker driven `stride_m` a step towards each line-up goal, the target at the
    origin heading `heading_of(k)`: her least distance from the target's centre, the
    goals in turn (each change of goal once), and what the last step answered."""
    nearest, goals, out = math.inf, [], None
    for k in range(steps):
        t = 0.5 * k
        fleet.partners.heard(TARGET, *at(0, 0), t, heading_deg=heading_of(k) % 360)
        fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, t)
        nearest = min(nearest, math.hypot(north, east))
        out, _ = run(ex, t, north, east)
        if not isinstance(out, NavTarget):
            break
        gn, ge = ne(out)
        if not goals or math.dist(goals[-1], (gn, ge)) > 0.6:
            goals.append((gn, ge))
        d = math.hypot(gn - north, ge - east)
        north, east = (gn, ge) if d <= stride_m else (north + stride_m * (gn - north) / d,
                                                       east + stride_m * (ge - east) / d)
    return nearest, goals, out


@pytest.mark.parametrize("start", [(0.0, 6.0), (0.3, 8.0), (-0.3, 8.0), (4.0, 5.0),
                                   (-6.0, 1.0), (0.0, 4.0)])
def test_the_way_round_keeps_clear_of_her_and_does_not_hunt(start: tuple[float, float]) -> None:
    fleet = Fleet()
    ex = fleet.executor(stern_dock())
    nearest, goals, out = walk(fleet, ex, *start)
    assert isinstance(out, DockOrder), goals  # lined up, then docked
    assert nearest >= ROUND_CLEAR_M - 0.05, (nearest, goals)
    assert len(goals) <= 3, goals  # corner, corner, line-up point: no zig-zag


def test_a_wobbling_target_does_not_make_the_way_round_hunt() -> None:
    fleet = Fleet()
    ex = fleet.executor(stern_dock())
    def wobble(k: int) -> float:
        return 90.0 + 15.0 * math.sin(k * 0.1)  # ±15° of hold heading, a 31 s swing

    nearest, goals, out = walk(fleet, ex, 0.0, 7.0, wobble)
    assert isinstance(out, DockOrder), goals
    assert nearest >= ROUND_CLEAR_M - 0.5, (nearest, goals)  # her corners swing with her
    sides = {math.copysign(1, n) for n, _ in goals if abs(n) > 1.0}  # the corners
    assert len(sides) == 1, goals  # round one side of her, chosen once


def test_a_stale_or_headingless_report_mid_line_up_keeps_the_last_leg() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor(stern_dock())
    goal, _ = run(ex, 0.0, 0.5, 8)
    for t, heading in ((0.5, None), (4.0, 90.0)):  # no heading; then 4 s old (stale)
        if heading is None:
            fleet.partners.heard(TARGET, *at(0, 0), t, heading_deg=None)
            fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, t)
        else:
            fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, t)
        again, _ = run(ex, t, 0.5, 7.6)
        assert isinstance(again, NavTarget) and ne(again) == pytest.approx(ne(goal)), t


def test_a_close_ring_lines_up_too_and_a_nan_side_goes_straight_in() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor([chain_item(0, chain.NAV_CLOSE_RING, TARGET, 300,
                                    chain.APPROACH_SIDE_STERN, north=0)])
    goal, _ = run(ex, 0.0, 6, 0)
    assert ne(goal) == pytest.approx((0.0, -4.0), abs=0.01)
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor([chain_item(0, chain.NAV_DOCK, TARGET, 300, math.nan, north=0)])
    order, _ = run(ex, 0.0, 6, 0)
    assert isinstance(order, DockOrder)


def test_a_dock_resumed_after_a_pause_lines_up_again_when_out_of_line() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor(stern_dock())
    order, _ = run(ex, 0.0, 0.2, -4.0)
    assert isinstance(order, DockOrder)
    # HOLD for 10 s; she drifts round to 6 m north of the target, out of line.
    holding_east(fleet, 10.0)
    goal, _ = run(ex, 10.0, 6.0, 0.0)
    assert isinstance(goal, NavTarget) and ne(goal) == pytest.approx((0.0, -4.0), abs=0.01)
    assert fleet.steps.report.progress == 0  # a line-up of its own, from 0
    holding_east(fleet, 10.5)
    again, _ = run(ex, 10.5, 0.4, -4.2)
    assert isinstance(again, DockOrder) and again.order > order.order  # a fresh DockLoop


def test_a_docker_already_coming_in_astern_docks_at_once() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor(stern_dock())
    order, _ = run(ex, 0.0, 0.4, -2.0)  # 2 m astern, 0.4 m off the line: in the cone
    assert isinstance(order, DockOrder)


@pytest.mark.parametrize("why", ["any side", "no heading", "stale", "line-up 0"])
def test_a_dock_goes_straight_in_without_what_a_line_up_needs(why: str) -> None:
    fleet = Fleet()
    items = stern_dock()
    if why == "any side":
        items[0] = chain_item(0, chain.NAV_DOCK, TARGET, 300, chain.APPROACH_SIDE_ANY, north=0)
    heading = None if why == "no heading" else 90.0
    heard_s = -DEFAULT_CONFIG.stale_s - 1 if why == "stale" else 0.0
    fleet.partners.heard(TARGET, *at(0, 0), heard_s, heading_deg=heading)
    fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
    if why == "line-up 0":
        cfg = dataclasses.replace(DEFAULT_CONFIG, lineup_m=0.0)
        fleet.steps.ctx = dataclasses.replace(fleet.steps.ctx, config=lambda: cfg)
    order, _ = run(ex := fleet.executor(items), 0.0, 6, 0)
    assert isinstance(order, DockOrder), why
    assert ex.current == 0


def test_port_and_starboard_docks_line_up_abeam() -> None:
    # A target facing north: her port side is west, her starboard east.
    for side, expected in ((chain.APPROACH_SIDE_PORT, (0.0, -4.0)),
                           (chain.APPROACH_SIDE_STARBOARD, (0.0, 4.0))):
        fleet = Fleet()
        fleet.partners.heard(TARGET, *at(0, 0), 0.0, heading_deg=0.0)
        fleet.says(TARGET, ChainState.HOLDING_TARGET, ME, 0.0)
        ex = fleet.executor([chain_item(0, chain.NAV_DOCK, TARGET, 300, side, north=0)])
        goal, _ = run(ex, 0.0, -6, expected[1] * 2)
        assert ne(goal) == pytest.approx(expected, abs=0.01), side


def test_an_aborted_stern_dock_lines_up_again_when_out_of_line() -> None:
    fleet = Fleet()
    holding_east(fleet, 0.0)
    ex = fleet.executor(stern_dock())
    order, _ = run(ex, 0.0, 0.2, -4.0)
    assert isinstance(order, DockOrder)
    fleet.dock = DockReport(order.order, 40, True, DockEnd(False, "Dock: target 1 lost", 0.5))
    holding_east(fleet, 0.5)
    goal, _ = run(ex, 0.5, 2.0, -3.0)  # swept 2 m north of her line: back to the point
    assert isinstance(goal, NavTarget) and ne(goal) == pytest.approx((0.0, -4.0), abs=0.01)
    holding_east(fleet, 1.0)
    again, _ = run(ex, 1.0, 0.3, -3.8)
    assert isinstance(again, DockOrder) and again.order > order.order


def test_a_partner_heading_nobody_can_hold_is_no_heading() -> None:
    partners = Partners()
    for hdg in (655.35, -1.0, math.nan, 360.01):  # UINT16_MAX cdeg: "unknown"
        partners.heard(TARGET, *at(0, 0), 0.0, heading_deg=hdg)
        assert partners.position(TARGET).heading_deg is None, hdg
    for hdg, held in ((359.99, 359.99), (360.0, 0.0), (0.0, 0.0)):  # 36000 cdeg: north
        partners.heard(TARGET, *at(0, 0), 0.0, heading_deg=hdg)
        assert partners.position(TARGET).heading_deg == held


def test_a_partner_at_a_pole_is_not_steered_to() -> None:
    partners = Partners()
    for lat in (90.0, -90.0):  # no local frame there: a dock would fault building one
        partners.heard(TARGET, lat, 0.0, 0.0, heading_deg=0.0)
        assert partners.position(TARGET) is None, lat


def test_the_chain_config_follows_the_parameter_declarations() -> None:
    from params import ParamStore

    store = ParamStore(PARAMS)
    assert ChainConfig.from_params(store) == DEFAULT_CONFIG
    assert [d.name for d in PARAMS][-2:] == ["CHAIN_LINEUP_M", "CHAIN_LINEUP_SPD"]
