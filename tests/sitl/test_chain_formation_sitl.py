"""The chain-formation steps flown in lock-step SITL with cameras and vision, driven by a
pymavlink ground station over UDP on 127.0.0.1 as the monitoring station would.

The first two boats of a three-boat chain (the contract's missions for s_0 and s_1):
boat 1 (system 1) holds as the docking target; boat 2 (system 2), 12 m astern of it,
docks with it by GPS and vision, separates back to its own station and holds there for
boat 3. Judged by independent truth: the simulator's contact sensor and the boats' true
positions, and what a pymavlink peer decoding the Corral dialect hears (MISSION_CURRENT,
MISSION_ITEM_REACHED, CORRAL_CHAIN_STATUS, COMMAND_ACK).
"""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from autopilot_bridge.link import free_loopback_port, open_link
from companion.modes import Mode
from mission import chain
from mission.dialect import corral
from mission.items import MissionItem, item
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl

M = corral
G = M.MAV_FRAME_GLOBAL_INT
F = 1
GAP_M = 12.0
START = chain.WAIT_FORMATION_START


def state(name: str) -> int:
    return getattr(M, f"CORRAL_CHAIN_STATE_{name}")


class Station:
    """A pymavlink GCS whose parser is the Corral dialect's, stepping the lock-step SITL
    while it waits (the simulator only moves when told to)."""

    def __init__(self, seed: int, boats: int = 2, scenario: str = "calm",
                 gap_m: float = GAP_M) -> None:
        port = free_loopback_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common",
                                               source_system=255, source_component=190)
        # The parser of the Corral dialect (common + the chain). pymavlink swaps in its own
        # dialect's on the first MAVLink 2 frame unless told it is MAVLink 2 already.
        self.conn.mav = corral.MAVLink(self.conn, srcSystem=255, srcComponent=190)
        self.conn.mav.robust_parsing = True
        self.conn.first_byte = False
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.sitl = Sitl(boats, [open_link(f"udpout:127.0.0.1:{port}")], seed=seed,
                         speedup=0.0, vision=True, scenario=SCENARIOS[scenario])
        for i, boat in enumerate(self.sitl.world.boats):  # a column heading north
            body = boat.hull.body
            body.position = (0.0, -gap_m * i)
            body.angle = math.pi / 2
            body.velocity = (0.0, 0.0)
            boat.hull.after_step = (0.0, 0.0, body.angle)
        self.frame = self.sitl.world.frame
        self.heard: list[tuple[float, object]] = []
        self.retried = 0
        self.scenario = scenario
        self.track: list[tuple[float, list[tuple[float, float, float]]]] = []
        """The boats' true (north, east, heading) after each run."""

    @property
    def mav(self):  # type: ignore[no-untyped-def]
        return self.conn.mav

    def point(self, north_m: float, east_m: float = 0.0) -> tuple[int, int]:
        lat, lon = self.frame.to_lat_lon(north_m, east_m)
        return round(lat * 1e7), round(lon * 1e7)

    def run(self, duration_s: float) -> None:
        self.sitl.run(duration_s)
        self.track.append((self.sitl.world.time_s, [
            (*self.truth_ne_m(i), b.hull.heading_rad)
            for i, b in enumerate(self.sitl.world.boats)]))
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            self.heard.append((self.sitl.world.time_s, msg))

    def until(self, cond, timeout_s: float, step_s: float = 0.5) -> bool:  # type: ignore[no-untyped-def]
        end = self.sitl.world.time_s + timeout_s
        while self.sitl.world.time_s < end:
            self.run(step_s)
            if cond():
                return True
        return False

    def until_retrying(self, cond, timeout_s: float, system_id: int,  # type: ignore[no-untyped-def]
                       retries: int = 1) -> bool:
        """`until`, as a station that restarts a failed step (MISSION_START) `retries`
        times: a dock may lose its target (DockLoop's DOCK_ABORT_S), which the station
        is told by CORRAL_CHAIN_STATUS FAILED and a "Chain:" STATUSTEXT."""
        end = self.sitl.world.time_s + timeout_s
        while self.sitl.world.time_s < end:
            self.run(0.5)
            if cond():
                return True
            states = self.chain_states(system_id)
            if states and states[-1][1] == state("FAILED") and self.retried < retries:
                self.retried += 1
                self.command(system_id, M.MAV_CMD_MISSION_START, 0, 0)
                self.run(1.0)
        return False

    def of(self, system_id: int, kind: str, since: int = 0) -> list:
        return [m for _, m in self.heard[since:]
                if m.get_srcSystem() == system_id and m.get_type() == kind]

    def upload(self, system_id: int, items: list[MissionItem]) -> int | None:
        """The mission protocol as a GCS speaks it: count, then each item asked for."""
        mark = len(self.heard)
        self.mav.mission_count_send(system_id, 1, len(items), 0)
        answered = 0
        for _ in range(200):
            self.run(0.05)
            for _, m in self.heard[mark:]:
                if m.get_srcSystem() != system_id:
                    continue
                if m.get_type() == "MISSION_ACK":
                    return m.type
                if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    it = items[m.seq]
                    self.mav.mission_item_int_send(
                        system_id, 1, it.seq, it.frame, it.command, it.current,
                        it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x,
                        it.y, it.z, 0)
                    answered += 1
            mark = len(self.heard)
        return None

    def command(self, system_id: int, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.mav.command_long_send(system_id, 0 if system_id == 0 else 1, command, 0, *p)

    def acks(self, system_id: int, command: int) -> list[int]:
        return [m.result for m in self.of(system_id, "COMMAND_ACK") if m.command == command]

    def chain_states(self, system_id: int) -> list[tuple[int, int, int]]:
        """(seq, state, partner) of each CORRAL_CHAIN_STATUS heard, repeats dropped."""
        out: list[tuple[int, int, int]] = []
        for m in self.of(system_id, "CORRAL_CHAIN_STATUS"):
            key = (m.seq, m.state, m.partner)
            if not out or out[-1] != key:
                out.append(key)
        return out

    def story(self) -> str:
        """What each boat said (chain states, texts) and where it truly is: for a failure."""
        lines = []
        for k in range(1, len(self.sitl.boats) + 1):
            texts = [m.text for m in self.of(k, "STATUSTEXT")]
            lines.append(f"boat {k} at {self.truth_ne_m(k - 1)}: {self.chain_states(k)} "
                         f"{texts[-8:]}")
        return "\n".join(lines)

    def truth_ne_m(self, index: int) -> tuple[float, float]:
        body = self.sitl.world.boats[index].hull.body
        return float(body.position.y), float(body.position.x)

    def close(self) -> None:
        self.sitl.close()
        self.conn.close()


def first_boat(s: Station) -> list[MissionItem]:
    """s_0 of a three-boat chain: hold for s_1, then for s_2 (the ring), then loiter."""
    p0 = s.point(0)
    return [
        item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1),
        item(1, G, M.MAV_CMD_NAV_WAYPOINT, 0, 3, 0, math.nan, *p0),
        item(2, M.MAV_FRAME_MISSION, START, F, 0),
        item(3, G, chain.NAV_HOLD_DOCK_TARGET, 2, 0, 0, 0, *p0),  # heading north
        item(4, G, chain.NAV_HOLD_DOCK_TARGET, 3, 0, 0, 0, *p0),
        item(5, G, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, *p0),
    ]


def middle_boat(s: Station) -> list[MissionItem]:
    """s_1: dock with s_0, separate back to P_1 while the boom pays out, hold for s_2."""
    p0, p1 = s.point(0), s.point(-GAP_M)
    return [
        item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1),
        item(1, G, M.MAV_CMD_NAV_WAYPOINT, 0, 3, 0, math.nan, *p1),
        item(2, M.MAV_FRAME_MISSION, START, F, 0),
        item(3, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.4, -1),
        item(4, G, chain.NAV_DOCK, 1, 120, chain.APPROACH_SIDE_STERN, 0, *p0),
        item(5, G, chain.NAV_SEPARATE, GAP_M, 0.4, 2.5, 0, *p1),
        item(6, G, chain.NAV_HOLD_DOCK_TARGET, 3, 0, 0, math.nan, *p1),
        item(7, G, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, *p1),
    ]


@pytest.fixture(params=["calm", "river"])
def station(request):  # type: ignore[no-untyped-def]
    s = Station(seed=5, scenario=request.param)
    yield s
    s.close()


def test_boat_2_docks_with_boat_1_separates_and_holds_while_boat_1_is_released(
        station: Station) -> None:
    """In `river` the current and the wind push both boats; GPS error is on in both."""
    s = station
    s.run(6.0)  # fixes, home, and each other's position reports heard
    assert s.upload(1, first_boat(s)) == M.MAV_MISSION_ACCEPTED
    assert s.upload(2, middle_boat(s)) == M.MAV_MISSION_ACCEPTED
    # Before the boats wait on it, the start is "not yet" (a retry is expected).
    s.command(0, START, F)
    s.run(0.5)
    assert s.acks(1, START) == s.acks(2, START) == [M.MAV_RESULT_TEMPORARILY_REJECTED]
    for sysid in (1, 2):
        s.command(sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        s.command(sysid, M.MAV_CMD_MISSION_START, 0, 0)
    assert s.until(lambda: all(
        (st := s.chain_states(k)) and st[-1][1] == state("WAITING_START") for k in (1, 2)),
        60.0), s.story()
    assert s.sitl.boats[0].autopilot.mode is Mode.AUTO
    # Another formation's start is not ours; ours, broadcast then addressed, releases both.
    s.command(0, START, 9)
    s.run(0.3)
    s.command(0, START, F)
    s.command(1, START, F)
    s.command(2, START, F)
    t_start = s.sitl.world.time_s
    s.run(0.5)
    for k in (1, 2):
        assert s.acks(k, START)[-4:] == [M.MAV_RESULT_TEMPORARILY_REJECTED, M.MAV_RESULT_DENIED,
                                          M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_ACCEPTED]

    # Boat 2 lines up astern of boat 1 (her stern is south: she heads north), reporting
    # progress as she closes on the line-up point; then her dock (a DockLoop) begins.
    assert s.until(lambda: any(m.progress > 0 for m in s.of(2, "CORRAL_CHAIN_STATUS")),
                   30.0), s.story()
    assert s.until(lambda: s.sitl.boats[1].autopilot._chain_order > 0, 60.0), s.story()
    # Pause boat 2 (HOLD) while it approaches, then resume: the dock starts afresh.
    mark, paused_s = len(s.heard), s.sitl.world.time_s
    s.command(2, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(Mode.HOLD))
    # The streams run on the wall clock, which lock-step outruns: wait for one of each.
    assert s.until(lambda: s.of(2, "MISSION_CURRENT", mark)
                   and s.of(2, "MISSION_CURRENT", mark)[-1].mission_state
                   == M.MISSION_STATE_PAUSED, 10.0, 0.2), s.story()
    ap2 = s.sitl.boats[1].autopilot
    assert ap2.mode is Mode.HOLD and s.sitl.world.boats[1].hull.command == (0.0, 0.0), \
        s.story()
    assert s.of(2, "CORRAL_CHAIN_STATUS", mark)[-1].state == state("IDLE")
    if (left_s := paused_s + 3.0 - s.sitl.world.time_s) > 0:
        s.run(left_s)  # a pause of 3 s, not a blink shorter than PAUSE_GAP_S
    order_before = ap2._chain_order
    s.command(2, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(Mode.AUTO))
    assert s.until(lambda: s.chain_states(2)[-1][:2] == (4, state("DOCK_APPROACH")), 5.0), \
        s.story()
    assert ap2._chain_order > order_before  # a new DockLoop for the resumed step

    # Boat 2 docks: contact with boat 1 by the simulator's truth.
    assert s.until_retrying(lambda: any(c.boats == (0, 1) for c in s.sitl.contacts.events),
                            120.0, 2), s.story()
    contact = next(c for c in s.sitl.contacts.events if c.boats == (0, 1))
    docking_s = contact.time_s - t_start
    states_2 = [st for _, st, _ in s.chain_states(2)]
    assert state("DOCK_APPROACH") in states_2 and state("DOCK_SERVO") in states_2
    # ... then separates to P_1 and holds there for boat 3.
    assert s.until(lambda: s.chain_states(2)[-1] == (6, state("HOLDING_TARGET"), 3), 120.0), \
        s.story()
    n, e = s.truth_ne_m(1)
    assert math.hypot(n + GAP_M, e) < 5.0, (n, e)  # 2.5 m accept radius + GPS error
    assert [st for st in s.chain_states(2) if st[0] == 4][-1] == (4, state("LATCHED"), 1)
    assert (5, state("SEPARATING"), 1) in s.chain_states(2)
    reached_2 = [m.seq for m in s.of(2, "MISSION_ITEM_REACHED")]
    assert reached_2[-3:] == [3, 4, 5]
    assert s.of(2, "MISSION_CURRENT")[-1].seq == 6
    # Boat 1 was released from its first hold by boat 2's LATCHED, and holds for boat 3.
    assert s.until(lambda: s.chain_states(1)[-1] == (4, state("HOLDING_TARGET"), 3), 5.0), \
        s.story()
    assert (3, state("HOLDING_TARGET"), 2) in s.chain_states(1)
    assert 3 in [m.seq for m in s.of(1, "MISSION_ITEM_REACHED")]
    # Boat 1 held its station, and in calm water its heading (north), from the start to
    # the contact, by truth. (In a cross current a boat that cannot push sideways drifts
    # off a steady heading and turns back to its point: the docker then sees a turned hull.)
    held = [b[0] for t, b in s.track if t_start <= t <= contact.time_s]
    assert held and max(math.hypot(n, e) for n, e, _ in held) < 4.0
    if s.scenario == "calm":
        assert max(abs(math.atan2(math.sin(h), math.cos(h))) for _, _, h in held) \
            < math.radians(30)
    mission_state = s.of(2, "MISSION_CURRENT")[-1].mission_state
    assert mission_state == M.MISSION_STATE_ACTIVE
    print(f"dock in {docking_s:.1f} s after the start, {s.retried} retried")


def ring_of_two(s: Station, gap_m: float) -> tuple[list[MissionItem], list[MissionItem]]:
    """The contract's N = 2 missions: s_0 holds twice for s_1, which docks, separates,
    closes the ring on s_0 and separates again."""
    p0, p1 = s.point(0), s.point(-gap_m)
    first = [
        item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1),
        item(1, G, M.MAV_CMD_NAV_WAYPOINT, 0, 3, 0, math.nan, *p0),
        item(2, M.MAV_FRAME_MISSION, START, F, 0),
        item(3, G, chain.NAV_HOLD_DOCK_TARGET, 2, 0, 0, 0, *p0),
        item(4, G, chain.NAV_HOLD_DOCK_TARGET, 2, 0, 0, 0, *p0),
        item(5, G, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, *p0),
    ]
    last = [
        item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1),
        item(1, G, M.MAV_CMD_NAV_WAYPOINT, 0, 3, 0, math.nan, *p1),
        item(2, M.MAV_FRAME_MISSION, START, F, 0),
        item(3, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.4, -1),
        item(4, G, chain.NAV_DOCK, 1, 120, chain.APPROACH_SIDE_STERN, 0, *p0),
        item(5, G, chain.NAV_SEPARATE, gap_m, 0.4, 2.5, 0, *p1),
        item(6, G, chain.NAV_CLOSE_RING, 1, 120, chain.APPROACH_SIDE_STERN, 0, *p0),
        item(7, G, chain.NAV_SEPARATE, gap_m, 0.4, 2.5, 0, *p1),
        item(8, G, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, *p1),
    ]
    return first, last


def test_two_boats_dock_separate_and_close_the_ring() -> None:
    gap_m = 9.0
    s = Station(seed=5, gap_m=gap_m)
    try:
        s.run(6.0)
        first, last = ring_of_two(s, gap_m)
        assert s.upload(1, first) == s.upload(2, last) == M.MAV_MISSION_ACCEPTED
        for sysid in (1, 2):
            s.command(sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            s.command(sysid, M.MAV_CMD_MISSION_START, 0, 0)
        assert s.until(lambda: all(
            (st := s.chain_states(k)) and st[-1][1] == state("WAITING_START") for k in (1, 2)),
            60.0), s.story()
        s.command(0, START, F)
        # Until boat 1 is released from its second hold, by the ring's close.
        assert s.until_retrying(lambda: s.chain_states(1)[-1][1] == state("DONE"), 240.0, 2), \
            s.story()
        # Two dockings by the simulator's truth, apart: the boats separated in between.
        contacts = [c.time_s for c in s.sitl.contacts.events if c.boats == (0, 1)]
        episodes = [t for i, t in enumerate(contacts) if i == 0 or t - contacts[i - 1] > 15.0]
        assert len(episodes) == 2, contacts
        s.run(0.5)
        assert (4, state("LATCHED"), 1) in s.chain_states(2)
        assert (6, state("RING_CLOSED"), 1) in s.chain_states(2)
        # Boat 1 held for the dock, held again, and was released by the ring's close.
        assert [st for st in s.chain_states(1) if st[0] in (3, 4)] == [
            (3, state("HOLDING_TARGET"), 2), (4, state("HOLDING_TARGET"), 2)]
        assert {3, 4} <= {m.seq for m in s.of(1, "MISSION_ITEM_REACHED")}
        assert s.until(lambda: s.of(1, "MISSION_CURRENT")[-1].mission_state
                       == M.MISSION_STATE_COMPLETE, 5.0)
        # ... and boat 2 goes on to separate again.
        assert s.until(lambda: s.chain_states(2)[-1] == (7, state("SEPARATING"), 1), 5.0)
        print(f"ring closed: contacts at {[round(t, 1) for t in episodes]} s, "
              f"{s.retried} dock(s) retried")
    finally:
        s.close()
