"""The station's commands against a scripted MAVLink peer on UDP: retried until answered,
asked again after TEMPORARILY_REJECTED, and a MAVLink 1 ACK understood."""

from __future__ import annotations

import threading

from pymavlink import mavutil

from autopilot_bridge.dialect import mavlink as M
from mission import chain
from mission.station.link import FleetLink
from mission.station.station import Station
from tests.sitl.sim_process import free_udp_port

PEER = 5


class Peer:
    """A boat that answers the formation start `answers` in turn (None: stays silent)."""

    def __init__(self, port: int, answers: list[int | None]) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}",
                                               source_system=PEER, source_component=1,
                                               dialect="all")
        self.answers = list(answers)
        self.heard = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Peer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.conn.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.conn.mav.heartbeat_send(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC,
                                         M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         M.ROVER_MODE_AUTO, 4)
            msg = self.conn.recv_match(type="COMMAND_LONG", blocking=True, timeout=0.2)
            if msg is None or msg.command != chain.WAIT_FORMATION_START \
                    or msg.target_system not in (0, PEER):
                continue
            self.heard += 1
            answer = self.answers.pop(0) if self.answers else M.MAV_RESULT_ACCEPTED
            if answer is not None:
                self.conn.mav.command_ack_send(msg.command, answer, 0, 0, 255, 190)


def _station(port: int) -> Station:
    st = Station(FleetLink(f"udpin:127.0.0.1:{port}"))
    assert st.run_until(lambda: PEER in st.fleet.boats, 10.0)
    return st


def test_the_start_is_asked_again_after_not_now_until_it_is_taken() -> None:
    port = free_udp_port()
    with Peer(port, [M.MAV_RESULT_TEMPORARILY_REJECTED, M.MAV_RESULT_TEMPORARILY_REJECTED,
                     M.MAV_RESULT_ACCEPTED]) as peer:
        st = _station(port)
        try:
            assert st.start_formation([PEER], 1) == {PEER: True}
            assert peer.heard == 3  # the broadcast, then twice addressed
        finally:
            st.close()


def test_a_lost_start_is_sent_again_and_silence_is_said() -> None:
    port = free_udp_port()
    with Peer(port, [None, M.MAV_RESULT_ACCEPTED]) as peer:
        st = _station(port)
        try:
            assert st.start_formation([PEER], 1) == {PEER: True}
            assert peer.heard == 2
        finally:
            st.close()
    with Peer(port2 := free_udp_port(), [None] * 20) as peer:
        st = _station(port2)
        try:
            assert st.start_formation([PEER], 1) == {PEER: False}
            assert any("no answer" in e.text for e in st.events)
            assert peer.heard >= 5
        finally:
            st.close()
