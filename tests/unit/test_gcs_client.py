"""The pymavlink GCS client speaks MAVLink 2 with the bridge's dialect from its first frame,
even when the boat's first frame is MAVLink 1, and leaves `MAVLINK20` alone."""

from __future__ import annotations

import os

import pytest

from autopilot_bridge.dialect import mavlink as M
from mission.gcs_client import Gcs
from tests.sitl.sim_process import free_udp_port
from tests.unit.raw_peer import RawBoat, parse

BOAT = 1


def test_gcs_heard_a_mavlink1_heartbeat_first_and_still_reads_and_sends_mavlink2(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MAVLINK20", raising=False)  # as a fresh process starts
    port = free_udp_port()
    gcs = Gcs(port, target_system=BOAT)
    boat = RawBoat(port, BOAT)
    try:
        boat.heartbeat_v1()
        hb = gcs.heartbeat(2.0)
        assert hb is not None and hb.custom_mode == M.ROVER_MODE_AUTO
        boat.send_v2(M.MAVLink_corral_chain_status_message(
            3, 7, M.MAV_CMD_NAV_WAYPOINT, M.CORRAL_CHAIN_STATE_HOLDING_TARGET, 2, 0))
        boat.send_v2(M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"x" * 50, 11, 1))
        chain = gcs.recv("CORRAL_CHAIN_STATUS", 2.0)
        assert chain is not None and (chain.formation_id, chain.seq, chain.partner) == (3, 7, 2)
        text = gcs.recv("STATUSTEXT", 2.0)
        assert text is not None and (text.id, text.chunk_seq) == (11, 1)

        gcs.send_heartbeat()  # through pymavlink's own `heartbeat_send`
        gcs.mav.command_long_send(BOAT, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
        frames = boat.datagrams(2.0)
        while len(frames) < 2 and (more := boat.datagrams(1.0)):
            frames += more
        assert [m.get_type() for m in parse(frames)] == ["HEARTBEAT", "COMMAND_LONG"]
        assert all(frame[0] == M.PROTOCOL_MARKER_V2 for frame in frames)
        assert {(m.get_srcSystem(), m.get_srcComponent()) for m in parse(frames)} == {(255, 190)}
        assert "MAVLINK20" not in os.environ
    finally:
        boat.close()
        gcs.close()
