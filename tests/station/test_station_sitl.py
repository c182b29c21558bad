"""The station against `corral sim` with three boats over loopback UDP: it finds them by
their heartbeats, moves their missions through a bad radio and back, arms them, starts
them and the formation, and stops them all when one leaves its steps."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from mission.station.fleet import chain_status_decoded
from mission.station.transfer import differences
from sim.sensors import SensorSpec
from sim.sitl import BOAT_SPACING_M
from tests.station.conftest import ORIGIN, Rig, hand_mission


def test_discovers_three_boats_where_the_sim_put_them(rig3: Rig) -> None:
    st = rig3.station
    assert st.discover(3, 30.0) == [1, 2, 3], rig3.sim.log()
    boats = st.fleet.boats
    # `corral sim` lines its boats up abreast, BOAT_SPACING_M apart to the east of the
    # origin: what each reports should put it there, within its GPS error (sigma per axis;
    # 4 sigma on each axis bounds a fair draw).
    bound_m = 4.0 * math.sqrt(2.0) * SensorSpec().gps_sigma_m
    for sid, b in boats.items():
        north, east = ORIGIN.to_ne_m(b.lat_deg, b.lon_deg)
        assert math.hypot(north, east - (sid - 1) * BOAT_SPACING_M) < bound_m
        assert b.mode == "HOLD" and not b.armed and b.link_quality > 0.95
    kinds = {(e.system_id, e.kind) for e in st.events}
    assert {(1, "discovered"), (2, "discovered"), (3, "discovered")} <= kinds


def test_three_missions_through_a_lossy_link_download_back_identical(lossy_rig3: Rig) -> None:
    st = lossy_rig3.station
    assert st.discover(3, 40.0) == [1, 2, 3], lossy_rig3.sim.log()
    missions = {sid: hand_mission(sid, 20.0, 6.0 * sid) for sid in (1, 2, 3)}
    ups = st.upload(missions)
    assert all(up.ok for up in ups.values()), {s: u.error for s, u in ups.items()}
    assert st.verify(missions) == {1: [], 2: [], 3: []}
    emu = lossy_rig3.emulator
    assert emu is not None and emu.to_gcs.stats.lost > 0 and emu.to_vehicle.stats.lost > 0


def test_a_mission_that_differs_is_reported_item_by_item() -> None:
    a = hand_mission(1, 10.0, 0.0)
    b = [*a[:2], a[2].__class__(**{**a[2].to_dict(), "param1": 2.0}), *a[3:]]
    assert differences(a, a) == []
    diff = differences(a, b)
    assert len(diff) == 1 and diff[0].startswith("item 2:")
    assert differences(a, a[:3]) == ["3 items back for 5 sent"]


def test_arms_starts_and_every_boat_answers_the_formation_start(rig3: Rig) -> None:
    st = rig3.station
    sids = st.discover(3, 30.0)
    assert sids == [1, 2, 3], rig3.sim.log()
    missions = {sid: hand_mission(sid, 15.0, 6.0 * sid) for sid in sids}
    assert all(u.ok for u in st.upload(missions).values())
    assert set(st.arm(sids).values()) == {M.MAV_RESULT_ACCEPTED}
    assert set(st.start_missions(sids).values()) == {M.MAV_RESULT_ACCEPTED}
    # The boats' own heartbeats say armed and AUTO.
    assert st.run_until(lambda: all(b.armed and b.mode == "AUTO"
                                    for b in st.fleet.boats.values()), 10.0)
    # On their way-points, waiting for the start (item 2), as an operator would see them.
    assert st.run_until(lambda: all(b.mission_seq == 2 for b in st.fleet.boats.values()),
                        30.0)
    st.watch_formation(sids, missions)
    took = st.start_formation(sids, formation_id=1)
    answers = [e for e in st.events if e.kind == "station" and "formation start" in e.text]
    assert len(answers) == 3 and not any("no answer" in e.text for e in answers)
    if chain_status_decoded():  # the executor runs the wait item: every boat goes on
        assert all(took.values()), answers


def test_a_boat_that_leaves_its_steps_stops_every_boat_in_loiter(rig3: Rig) -> None:
    st = rig3.station
    sids = st.discover(3, 30.0)
    missions = {sid: hand_mission(sid, 15.0, 6.0 * sid) for sid in sids}
    assert all(u.ok for u in st.upload(missions).values())
    st.arm(sids)
    st.start_missions(sids)
    st.watch_formation(sids, missions)
    st.start_formation(sids)
    assert st.formation is not None and st.formation.failure is None
    # Boat 2 is put in HOLD behind the formation's back (as a failsafe would), by a bare
    # COMMAND_LONG that the station's own bookkeeping never sees.
    st.link.send(M.MAVLink_command_long_message(2, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                                M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                M.ROVER_MODE_HOLD, 0, 0, 0, 0, 0))
    assert st.run_until(lambda: st.formation.failure is not None, 10.0)
    assert "boat 2" in st.formation.failure
    assert st.run_until(lambda: all(b.mode == "LOITER" for b in st.fleet.boats.values()), 10.0)
    assert any("STOPPING" in e.text for e in st.events)
