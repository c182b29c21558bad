"""DOCK over MAVLink in lock-step SITL: two boats with cameras and vision, a pymavlink GCS.

Boat 1 (system 1) looks for boat 2, which floats 4 m ahead of it (centre to centre),
stationary, in `calm`. Truth: the simulator's contact sensor and the boats' true
positions; the result as the GCS hears it over UDP on 127.0.0.1.
"""

from __future__ import annotations

import logging
import math

import pytest
from pymavlink import mavutil

from autopilot_bridge.dock_command import MAV_RESULT_CANCELLED
from autopilot_bridge.link import free_loopback_port, open_link
from companion.modes import Mode
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl

M = mavutil.mavlink
DOCK = M.MAV_CMD_USER_1
GAP_M = 4.0


class Scene:
    def __init__(self, seed: int = 1, scenario: str = "calm", gap_m: float = GAP_M,
                 turned_away_rad: float = 0.0) -> None:
        port = free_loopback_port()
        self.gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common",
                                              source_system=255, source_component=190)
        self.sitl = Sitl(2, [open_link(f"udpout:127.0.0.1:{port}")], seed=seed, speedup=0.0,
                         vision=True, scenario=SCENARIOS[scenario])
        for i, boat in enumerate(self.sitl.world.boats):  # a column heading north
            body = boat.hull.body
            body.position = (0.0, gap_m * i)
            body.angle = math.pi / 2 - (turned_away_rad if i == 0 else 0.0)
            body.velocity = (0.0, 0.0)
            boat.hull.after_step = (0.0, 0.0, body.angle)
        self.ap = self.sitl.boats[0].autopilot
        self.heard: list[tuple[float, object]] = []

    def run(self, duration_s: float) -> None:
        self.sitl.run(duration_s)
        while (msg := self.gcs.recv_match(blocking=False)) is not None:
            if msg.get_srcSystem() == 1:
                self.heard.append((self.sitl.world.time_s, msg))

    def ready(self) -> None:
        self.run(6.0)  # fix, home, and the partner's GLOBAL_POSITION_INT heard
        assert self.ap.arm().accepted

    def command(self, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.gcs.mav.command_long_send(1, 1, DOCK, 0, *p)

    def acks(self) -> list:
        return [m for _, m in self.heard if m.get_type() == "COMMAND_ACK" and m.command == DOCK]

    def texts(self) -> list[str]:
        return [m.text for _, m in self.heard if m.get_type() == "STATUSTEXT"]

    def close(self) -> None:
        self.sitl.close()
        self.gcs.close()


@pytest.fixture
def scene():
    s = Scene()
    yield s
    s.close()


def test_the_partner_is_heard_from_its_own_position_reports_and_no_frame_is_echoed(
        scene: Scene) -> None:
    heard_by_1: list[int] = []
    sent_by_2: list[tuple[float, float]] = []

    def listen(msg: object) -> None:
        heard_by_1.append(msg.get_srcSystem())
        if msg.get_type() == "GLOBAL_POSITION_INT":
            sent_by_2.append((msg.lat / 1e7, msg.lon / 1e7))

    scene.sitl.router.subscribe_local(1, listen)
    scene.run(6.0)
    assert heard_by_1 and set(heard_by_1) == {2}  # boat 2's frames, none of boat 1's own
    now = scene.sitl.world.clock.now_s()
    for me, partner in ((0, 2), (1, 1)):
        fix = scene.sitl.boats[me].autopilot.partners.position(partner)
        # GLOBAL_POSITION_INT at 5 Hz of the link (wall) clock, which lock-step outruns.
        assert fix is not None and fix.age_s(now) <= scene.ap.params.get("DOCK_GPS_STALE")
        ap = scene.sitl.boats[me].autopilot
        sender = scene.sitl.boats[partner - 1].autopilot
        if partner == 2:  # what it keeps is the partner's last report
            assert (fix.lat_deg, fix.lon_deg) == sent_by_2[-1]
        # ...and, seen from this boat's own GPS position, the line of two boats 4 m apart
        # in the simulator's truth, to the two receivers' error (each says its eph).
        north, east = ap.nav.to_ne_m(fix.lat_deg, fix.lon_deg)
        own_n, own_e = ap.nav.to_ne_m(*ap.nav.position())
        truth_n = GAP_M if partner == 2 else -GAP_M
        bound_m = 2 * math.hypot(ap.nav.gps.eph_m, sender.nav.gps.eph_m)
        assert math.hypot(north - own_n - truth_n, east - own_e) < bound_m


@pytest.mark.parametrize("scenario", ["calm", "river"])
def test_a_boat_commanded_to_dock_makes_contact_and_reports_it(scenario: str, caplog) -> None:
    """In `river` the partner drifts freely with the current and the wind; GPS error is on
    in both (σ 1.5 m per axis per receiver)."""
    caplog.set_level(logging.INFO, logger="corral.docking.switch")
    scene = Scene(seed=1, scenario=scenario)
    try:
        _dock_and_check(scene, caplog)
    finally:
        scene.close()


def test_a_sarsa_dock_commanded_over_mavlink_makes_contact_and_keeps_what_it_learned(
        caplog) -> None:
    """DOCK_LAW 2: SARSA(λ) steers loop A, learning on line; the table the next dock
    starts from is the one this dock left (no state dir: kept in memory)."""
    import numpy as np

    from companion.docking.sarsa import SarsaConfig, initial_table

    caplog.set_level(logging.INFO, logger="corral.docking.switch")
    scene = Scene(seed=1, scenario="river")
    try:
        scene.ap.params.set("DOCK_LAW", 2)
        _dock_and_check(scene, caplog)
        servo = scene.ap.dock_loop.sarsa
        assert servo is not None and servo.steps > 5
        kept = scene.ap.dock_learning.table
        assert kept is not None and not np.array_equal(kept, initial_table(SarsaConfig()))
        assert np.array_equal(kept, servo.learner.q)
    finally:
        scene.close()


def _dock_and_check(scene: Scene, caplog) -> None:
    scene.ready()
    t0 = scene.sitl.world.time_s
    scene.command(2, 30)
    for _ in range(60):
        scene.run(0.5)
        if any(a.result != M.MAV_RESULT_IN_PROGRESS for a in scene.acks()):
            break
    contacts = [c for c in scene.sitl.contacts.events if c.boats == (0, 1)]
    assert contacts, "no hull contact"
    acks = scene.acks()
    progress = [a.progress for a in acks if a.result == M.MAV_RESULT_IN_PROGRESS]
    assert progress and progress == sorted(progress) and progress[-1] >= 50
    assert acks[-1].result == M.MAV_RESULT_ACCEPTED and acks[-1].progress == 100
    assert acks[-1].target_system == 255 and acks[-1].target_component == 190
    assert any(t.startswith("Dock: contact with 2") for t in scene.texts())
    assert scene.ap.mode is Mode.HOLD
    switches = scene.ap.dock_loop.switch.switches
    assert switches[0].to.value == "A"  # started in B, switched to A
    assert any("outer loop A" in r.getMessage() for r in caplog.records)
    docking_s = contacts[0].time_s - t0
    assert docking_s < 15.0


def test_loop_b_brings_a_boat_that_cannot_see_its_partner_to_where_it_can() -> None:
    """8 m apart, the docking boat turned 57° away: the partner is out of its camera
    until GPS guidance (loop B) has turned it and closed in."""
    scene = Scene(seed=2, gap_m=8.0, turned_away_rad=1.0)
    try:
        scene.ready()
        assert not scene.ap.vision.report.found
        t0 = scene.sitl.world.time_s
        scene.command(2, 40)
        for _ in range(80):
            scene.run(0.5)
            if any(a.result != M.MAV_RESULT_IN_PROGRESS for a in scene.acks()):
                break
        assert scene.acks()[-1].result == M.MAV_RESULT_ACCEPTED
        assert any(c.boats == (0, 1) for c in scene.sitl.contacts.events)
        first = scene.ap.dock_loop.switch.switches[0]
        assert first.to.value == "A" and first.time_s - t0 > 1.0  # B steered first
        progress = [a.progress for a in scene.acks() if a.result == M.MAV_RESULT_IN_PROGRESS]
        assert any(0 < p < 25 for p in progress)  # approach progress while in B
    finally:
        scene.close()


def test_a_dock_in_progress_is_cancelled_and_the_boat_holds(scene: Scene) -> None:
    scene.ready()
    scene.command(2, 0)
    scene.run(1.5)
    assert scene.ap.mode is Mode.DOCK
    assert next(a.result for a in scene.acks()) == M.MAV_RESULT_IN_PROGRESS
    # COMMAND_CANCEL is not in pymavlink's dialects yet: the dock command's own cancel.
    scene.command(0)
    scene.run(0.5)
    assert scene.acks()[-1].result == MAV_RESULT_CANCELLED
    assert scene.ap.mode is Mode.HOLD
    assert scene.sitl.world.boats[0].hull.command == (0.0, 0.0)
    assert [a.result for a in scene.acks()].count(MAV_RESULT_CANCELLED) == 1


def test_bad_dock_commands_are_denied_and_nothing_moves(scene: Scene) -> None:
    scene.ready()
    for params in ((math.nan, 0), (1, 0), (7, 0), (2.5, 0), (2, -1), (2, math.inf)):
        before = len(scene.acks())
        scene.command(*params)
        scene.run(0.3)
        new = scene.acks()[before:]
        assert [a.result for a in new] == [M.MAV_RESULT_DENIED], params
        assert scene.ap.mode is Mode.HOLD, params
    assert scene.sitl.world.boats[0].hull.command == (0.0, 0.0)
    # DOCK by mode number alone has no partner: refused, not entered.
    scene.gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(Mode.DOCK))
    scene.run(0.3)
    set_mode_acks = [m for _, m in scene.heard
                     if m.get_type() == "COMMAND_ACK" and m.command == M.MAVLINK_MSG_ID_SET_MODE]
    assert [a.result for a in set_mode_acks] == [M.MAV_RESULT_FAILED]
    assert scene.ap.mode is Mode.HOLD


def test_a_dock_that_never_sees_its_partner_times_out_into_hold(scene: Scene) -> None:
    """Boat 2 docks with boat 1, which is behind it: out of its camera's sight."""
    scene.run(6.0)
    ap2 = scene.sitl.boats[1].autopilot
    assert ap2.arm().accepted
    assert ap2.dock(1, 2.0).accepted
    scene.run(3.0)
    assert ap2.mode is Mode.HOLD
    assert ap2.dock_loop.end is not None and not ap2.dock_loop.end.success
    assert "timeout" in ap2.dock_loop.end.reason
