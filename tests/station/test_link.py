"""The station's link speaks MAVLink 2 with the bridge's dialect whatever a boat says first:
a MAVLink 1 HEARTBEAT heard first (an old radio, a mavutil peer) must not leave it on
MAVLink 1, where CORRAL_CHAIN_STATUS and STATUSTEXT's chunk fields do not exist."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.vehicle import statustext_chunks
from mission.station.link import GCS_COMPONENT_ID, GCS_SYSTEM_ID, FleetLink
from mission.station.station import Station
from tests.sitl.sim_process import free_udp_port
from tests.unit.raw_peer import RawBoat, parse

BOAT = 4
TEXT = ("Dock: lost sight of boat 3 at 2.5 m while closing in; backing off to 8 m "
        "and searching again before the operator is asked")


@pytest.fixture
def no_mavlink20(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Start as a fresh process would: no `MAVLINK20` left by an earlier mavutil peer."""
    monkeypatch.delenv("MAVLINK20", raising=False)
    yield
    assert "MAVLINK20" not in os.environ  # the link never set it


def test_a_boat_heard_first_in_mavlink1_still_reports_its_chain_step_and_long_text(
        no_mavlink20: None) -> None:
    port = free_udp_port()
    st = Station(FleetLink(f"udpin:127.0.0.1:{port}"))
    boat = RawBoat(port, BOAT)
    try:
        assert boat.heartbeat_v1()[0] == M.PROTOCOL_MARKER_V1
        assert st.run_until(lambda: BOAT in st.fleet.boats, 5.0)
        assert st.fleet.boats[BOAT].custom_mode == M.ROVER_MODE_AUTO  # the v1 frame, parsed
        boat.send_v2(M.MAVLink_corral_chain_status_message(
            2, 5, M.MAV_CMD_NAV_WAYPOINT, M.CORRAL_CHAIN_STATE_DOCK_APPROACH, 3, 12))
        chunks = statustext_chunks(TEXT)
        assert len(chunks) == 3
        for seq, chunk in enumerate(chunks):
            boat.send_v2(M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, chunk, 9, seq))

        def heard() -> bool:
            return st.fleet.boats[BOAT].chain is not None and \
                any(e.kind == "text" for e in st.events)

        assert st.run_until(heard, 5.0)
        chain = st.fleet.boats[BOAT].chain
        assert chain is not None
        assert (chain.formation_id, chain.seq, chain.state_name, chain.partner,
                chain.progress) == (2, 5, "DOCK_APPROACH", 3, 12)
        (text,) = [e for e in st.events if e.kind == "text"]
        assert text.text == f"boat {BOAT}: {TEXT}"  # one text, not three
        sent: list[bytes] = []  # everything the station sent the boat, heartbeats at 1 Hz

        def heartbeat_heard() -> bool:
            sent.extend(boat.datagrams(0.0))
            return any(m.get_type() == "HEARTBEAT" for m in parse(sent))

        assert st.run_until(heartbeat_heard, 3.0)
        assert all(frame[0] == M.PROTOCOL_MARKER_V2 for frame in sent)
    finally:
        boat.close()
        st.close()


def test_the_link_sends_corral_messages_in_mavlink2_after_a_mavlink1_frame(
        no_mavlink20: None) -> None:
    port = free_udp_port()
    link = FleetLink(f"udpin:127.0.0.1:{port}")
    boat = RawBoat(port, BOAT)
    try:
        boat.heartbeat_v1()
        (hb,) = link.receive(2.0)
        assert hb.get_type() == "HEARTBEAT" and hb.get_srcSystem() == BOAT
        link.send(M.MAVLink_corral_chain_status_message(
            1, 0, 0, M.CORRAL_CHAIN_STATE_WAITING_START, 0, 0))
        (frame,) = boat.datagrams(2.0)
        assert frame[0] == M.PROTOCOL_MARKER_V2
        (msg,) = parse([frame])
        assert msg.get_type() == "CORRAL_CHAIN_STATUS"
        assert (msg.get_srcSystem(), msg.get_srcComponent()) == (GCS_SYSTEM_ID,
                                                                  GCS_COMPONENT_ID)
        assert msg.state == M.CORRAL_CHAIN_STATE_WAITING_START
        assert link.conn.mavlink20()  # what pymavlink's own helpers ask
    finally:
        boat.close()
        link.close()


def test_a_boat_heard_first_in_mavlink2_does_not_set_mavlink20_for_the_process(
        no_mavlink20: None) -> None:
    """mavutil's switch to MAVLink 2 on a first MAVLink 2 frame sets it for every later
    connection of the process; the link needs no switch, so it sets nothing."""
    port = free_udp_port()
    link = FleetLink(f"udpin:127.0.0.1:{port}")
    boat = RawBoat(port, BOAT)
    try:
        boat.send_v2(M.MAVLink_heartbeat_message(M.MAV_TYPE_SURFACE_BOAT,
                                                 M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                                 M.MAV_STATE_ACTIVE, 3))
        (hb,) = link.receive(2.0)
        assert hb.get_type() == "HEARTBEAT"
        assert "MAVLINK20" not in os.environ
    finally:
        boat.close()
        link.close()
