"""CORRAL_CHAIN_STATUS and the formation start over a real UDP link, one boat at a time.

The vehicle is the full stack (autopilot, bridge, router) on the simulator's boards;
what the tests read is what went over the wire.
"""

from __future__ import annotations

import glob
import math
import re
from dataclasses import replace
from pathlib import Path

import pymavlink
import pytest
from pymavlink.dialects.v20 import all as stock_all

from autopilot_bridge.chain_status import chain_fields
from autopilot_bridge.dialect import mavlink as M
from companion.chain_steps import ChainState, PeerStatus
from companion.docking.dock_mode import DockEnd
from companion.modes import Mode
from mission import chain
from mission.dialect import corral
from mission.items import MissionItem, MissionType
from sim.world import DEFAULT_ORIGIN
from tests.unit.vehicle_harness import VehicleHarness, of_type

START = chain.WAIT_FORMATION_START
STATUS_ID = 31100


def command_long(command: int, *params: float, target: int = 1) -> object:
    p = [*params, *[0.0] * (7 - len(params))]
    return M.MAVLink_command_long_message(target, 1, command, 0, *p)


def wait_mission(formation: int = 1, timeout_s: float = 0.0) -> list[MissionItem]:
    return [MissionItem(0, M.MAV_FRAME_MISSION, START, 0, 1, formation, timeout_s, 0, 0, 0, 0,
                        0.0),
            MissionItem(1, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 1, 0, 0, 0,
                        math.nan, round(DEFAULT_ORIGIN[0] * 1e7),
                        round(DEFAULT_ORIGIN[1] * 1e7), 0.0)]


def load(h: VehicleHarness, items: list[MissionItem]) -> None:
    h.autopilot.missions.replace(MissionType.MISSION, items)
    h.autopilot.mission_replaced(MissionType.MISSION)


def ready(h: VehicleHarness) -> None:
    h.run(3.0)  # a fix, home
    assert h.autopilot.arm().accepted


def streamed(h: VehicleHarness) -> list:
    """What the streams send in the next 1.1 s of the link clock (the vehicle at rest)."""
    h.clock.advance(1.1)
    h.vehicle.update()
    return h.received()


def statuses(msgs: list) -> list:
    return of_type(msgs, "CORRAL_CHAIN_STATUS")


def test_the_message_id_is_used_by_no_dialect_pymavlink_ships() -> None:
    xml_dir = Path(pymavlink.__file__).parent / "dialects" / "v20"
    ids = {int(m) for f in glob.glob(str(xml_dir / "*.xml"))
           for m in re.findall(r'<message id="(\d+)"', Path(f).read_text())}
    assert len(ids) > 300 and STATUS_ID not in ids
    assert corral.MAVLINK_MSG_ID_CORRAL_CHAIN_STATUS == STATUS_ID
    # Registered into the bridge's dialect as the generator built it (one class, one CRC).
    assert stock_all is M and M.mavlink_map[STATUS_ID] is corral.MAVLink_corral_chain_status_message
    assert corral.MAVLink_corral_chain_status_message.fieldnames == [
        "formation_id", "seq", "command", "state", "partner", "progress"]


def test_our_frame_decodes_with_the_generated_dialect() -> None:
    frame = M.MAVLink_corral_chain_status_message(1, 4, chain.NAV_DOCK, 4, 2, 60).pack(
        M.MAVLink(None, srcSystem=3, srcComponent=1))
    (msg,) = corral.MAVLink(None).parse_buffer(frame)
    assert (msg.get_srcSystem(), msg.formation_id, msg.seq, msg.command, msg.state,
            msg.partner, msg.progress) == (3, 1, 4, chain.NAV_DOCK,
                                           corral.CORRAL_CHAIN_STATE_DOCK_SERVO, 2, 60)


def test_a_boat_streams_its_step_at_2_hz_and_at_once_on_a_change() -> None:
    with VehicleHarness() as h:
        out = h.run(3.0)  # the streams run on the link clock: here the harness's, at rest
        first = statuses(out)
        assert first and first[-1].state == ChainState.IDLE and first[-1].seq == 0xFFFF
        load(h, wait_mission(formation=4))
        ready(h)
        out = h.deliver(command_long(M.MAV_CMD_MISSION_START, 0, 0))
        out += h.run(0.6)
        said = statuses(out)
        assert said and said[-1].state == ChainState.WAITING_START
        assert (said[-1].formation_id, said[-1].seq, said[-1].command) == (4, 0, START)
        counts = []
        for _ in range(4):  # 2 Hz of the link clock: one every 0.5 s, nothing between
            h.clock.advance(0.25)
            h.vehicle.update()
            counts.append(len(statuses(h.received())))
        assert counts in ([1, 0, 1, 0], [0, 1, 0, 1])


def test_the_start_is_answered_by_what_the_boat_is_doing() -> None:
    with VehicleHarness() as h:
        load(h, wait_mission(formation=1))
        ready(h)
        # In HOLD, on the wait: not yet. Another formation, or a non-id: denied.
        for params, result in (((1,), M.MAV_RESULT_TEMPORARILY_REJECTED),
                               ((2,), M.MAV_RESULT_DENIED),
                               ((math.nan,), M.MAV_RESULT_DENIED),
                               ((1.5,), M.MAV_RESULT_DENIED),
                               ((300,), M.MAV_RESULT_DENIED)):
            out = h.deliver(command_long(START, *params, target=0))
            assert [(a.command, a.result) for a in of_type(out, "COMMAND_ACK")] == [
                (START, result)], params
        assert h.autopilot.start_mission().accepted
        h.run(1.0)
        assert h.autopilot.executor.current == 0  # still waiting
        out = h.deliver(command_long(START, 1, target=0))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_ACCEPTED]
        out = h.deliver(command_long(START, 1, target=1))  # the addressed copy
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [M.MAV_RESULT_ACCEPTED]
        assert not of_type(h.deliver(command_long(START, 1, target=2)), "COMMAND_ACK")
        out = h.run(1.0)
        assert 0 in [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")]
        assert statuses(out)[-1].state == ChainState.DONE  # loitering after the chain


def test_a_failed_step_is_said_shown_in_mission_current_and_tried_again() -> None:
    with VehicleHarness() as h:
        load(h, wait_mission(formation=1, timeout_s=2.0))
        ready(h)
        assert h.autopilot.start_mission().accepted
        out = h.run(3.0)
        texts = [t.text for t in of_type(out, "STATUSTEXT")]
        assert "Chain: no start of formation 1 in 2 s" in texts
        out += streamed(h)
        current = of_type(out, "MISSION_CURRENT")[-1]
        assert (current.seq, current.mission_state) == (0, M.MISSION_STATE_PAUSED)
        assert statuses(out)[-1].state == ChainState.FAILED
        assert h.autopilot.mode is Mode.AUTO  # keeping station where it waited
        # MISSION_START tries the failed item again.
        out = h.deliver(command_long(M.MAV_CMD_MISSION_START, 0, 0))
        out += h.run(0.6) + streamed(h)
        assert statuses(out)[-1].state == ChainState.WAITING_START
        current = of_type(out, "MISSION_CURRENT")[-1]
        assert current.mission_state == M.MISSION_STATE_ACTIVE


def test_another_boats_status_is_heard_and_our_own_is_not() -> None:
    with VehicleHarness(system_id=2) as h:
        peer = M.MAVLink(None, srcSystem=5, srcComponent=1)
        msg = M.MAVLink_corral_chain_status_message(1, 3, chain.NAV_HOLD_DOCK_TARGET,
                                                    ChainState.HOLDING_TARGET, 2, 0)
        (heard,) = M.MAVLink(None).parse_buffer(msg.pack(peer))
        h.vehicle.handle(heard, 0)
        status = h.autopilot.chain_peers.status(5)
        assert status is not None
        assert (status.seq, status.state, status.partner) == (3, ChainState.HOLDING_TARGET, 2)
        (own,) = M.MAVLink(None).parse_buffer(msg.pack(M.MAVLink(None, srcSystem=2)))
        h.vehicle.hear_local(own)
        assert h.autopilot.chain_peers.status(2) is None


@pytest.mark.parametrize("mode", [Mode.HOLD, Mode.LOITER])
def test_a_paused_chain_step_says_idle(mode: Mode) -> None:
    with VehicleHarness() as h:
        load(h, wait_mission())
        ready(h)
        assert h.autopilot.start_mission().accepted
        out = h.run(0.6)
        assert statuses(out)[-1].state == ChainState.WAITING_START
        assert h.autopilot.set_mode(mode).accepted
        out = h.run(0.6)
        assert statuses(out)[-1].state == ChainState.IDLE


def test_a_new_mission_docks_afresh_not_on_the_last_missions_ended_dock() -> None:
    with VehicleHarness(extra_params={"CHAIN_DOCK_TRIES": 1}) as h:  # one abort fails it
        ap = h.autopilot
        lat, lon = DEFAULT_ORIGIN
        dock = [MissionItem(0, M.MAV_FRAME_GLOBAL_INT, chain.NAV_DOCK, 0, 1, 5, 60, 0, 0,
                            round(lat * 1e7), round(lon * 1e7), 0.0)]
        load(h, dock)
        ready(h)
        now = ap.clock.now_s()
        ap.chain_peers.heard(PeerStatus(5, 1, 3, chain.NAV_HOLD_DOCK_TARGET,
                                        ChainState.HOLDING_TARGET, 1, 0, now + 60.0))
        ap.partners.heard(5, lat + 1e-4, lon, now + 60.0)
        assert ap.start_mission().accepted
        h.run(1.0)
        first = ap.chain_dock
        assert first is not None and first.end is None and first.partner == 5
        first.end = DockEnd(False, "Dock: target 5 lost", ap.clock.now_s())
        h.run(0.6)
        assert ap.executor.failed == "dock with 5: target 5 lost"
        load(h, dock)  # the same mission again: a new executor, its orders from 1 again
        assert ap.start_mission().accepted
        h.run(1.0)
        assert ap.executor.failed is None
        assert ap.chain_dock is not None and ap.chain_dock is not first
        assert ap.chain_dock.end is None


def test_a_chain_mission_replaced_by_a_plain_one_says_no_formation_and_idle() -> None:
    with VehicleHarness() as h:
        load(h, wait_mission(formation=4))
        assert chain_fields(h.autopilot)[0] == 4
        load(h, [replace(wait_mission()[1], seq=0)])
        formation, seq, command, state, _, _ = chain_fields(h.autopilot)
        assert (formation, seq, command, state) == (0, 0, M.MAV_CMD_NAV_LOITER_UNLIM,
                                                    ChainState.IDLE)
        load(h, wait_mission(formation=9))  # and back: the new list's formation
        assert chain_fields(h.autopilot)[:3] == (9, 0, START)
