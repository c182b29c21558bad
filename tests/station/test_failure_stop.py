"""A boat that fails its chain step: the station stops every boat and says why.

The boats' executor of the chain steps (which says "Chain: ..." on a failure) is another
branch; here the failing boat is a scripted MAVLink peer on the same UDP link beside real
`corral sim` boats, saying what chain-contract.md says a failing boat says."""

from __future__ import annotations

from pathlib import Path

from pymavlink import mavutil

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.vehicle import statustext_chunks
from companion.clock import SimClock, WallClock
from mission.station.link import FleetLink
from mission.station.station import Station
from tests.sitl.sim_process import SimProcess, free_udp_port
from tests.station.conftest import hand_mission

PEER = 9


class ScriptedLink:
    """The station's link with a script on the other end: what `inbox` holds arrives at
    the next `receive`, and waiting is the simulated clock's, so no test sleeps."""

    source_system = 255

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock
        self.inbox: list[object] = []
        self.sent: list[object] = []
        self.mav = M.MAVLink(None, srcSystem=PEER, srcComponent=1)

    def say(self, msg: object) -> None:
        """`msg` from the boat, as the station's parser reads it off the wire."""
        self.inbox.append(M.MAVLink(None).parse_char(msg.pack(self.mav)))  # type: ignore[attr-defined]
        self.mav.seq = (self.mav.seq + 1) % 256

    def send(self, msg: object) -> None:
        self.sent.append(msg)

    def receive(self, timeout_s: float) -> list[object]:
        self.clock.advance(max(timeout_s, 0.01))
        out, self.inbox = self.inbox, []
        return out

    def close(self) -> None:
        pass


def test_a_long_chain_failure_reason_stops_the_formation_with_all_of_it() -> None:
    """The reason is longer than one STATUSTEXT: the boat sends it in chunks, and the
    station stops the formation with the whole reason, not its first 50 bytes."""
    reason = ("Chain: NAV_SEPARATE from 2 stalled 4.0 m short of its point with the boom "
              "out; holding station clear of the partner")
    clock = SimClock(100.0)
    link = ScriptedLink(clock)
    st = Station(link, clock)  # type: ignore[arg-type]
    beat = M.MAVLink_heartbeat_message(
        M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC,
        M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED,
        M.ROVER_MODE_AUTO, M.MAV_STATE_ACTIVE, 3)
    link.say(beat)
    st.pump()
    st.watch_formation([PEER], {PEER: []})
    st.formation.started_s = st.now_s()
    link.say(beat)
    st.pump()
    assert st.formation.failure is None
    chunks = statustext_chunks(reason)
    assert len(chunks) == 3
    for seq, chunk in enumerate(chunks):  # as the vehicle sends it: one id, in one go
        link.say(M.MAVLink_statustext_message(M.MAV_SEVERITY_WARNING, chunk, 12, seq))
    st.pump()
    assert st.formation.failure == f"boat {PEER}: {reason}"
    assert any(e.text.startswith("STOPPING the formation: boat 9: Chain: NAV_SEPARATE")
               and e.text.endswith("partner; all boats to LOITER") for e in st.events)
    orders = [m for m in link.sent if m.get_type() == "COMMAND_LONG"  # type: ignore[attr-defined]
              and m.command == M.MAV_CMD_DO_SET_MODE]  # type: ignore[attr-defined]
    assert orders and orders[0].param2 == M.ROVER_MODE_LOITER  # type: ignore[attr-defined]


def test_a_chain_failure_text_stops_every_boat_in_loiter(tmp_path: Path) -> None:
    port = free_udp_port()
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=PEER,
                                      source_component=1, dialect="all")
    with SimProcess(tmp_path / "state", port, boats=2, speedup=2.0) as sim:
        st = Station(FleetLink(f"udpin:127.0.0.1:{port}"))
        clock = WallClock()
        try:
            def peer_heartbeat() -> None:
                peer.mav.heartbeat_send(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC,
                                        M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                                        | M.MAV_MODE_FLAG_SAFETY_ARMED, M.ROVER_MODE_AUTO, 4)
            peer_heartbeat()
            assert st.discover(2, 30.0) == [1, 2], sim.log()
            missions = {s: hand_mission(s, 10.0, 6.0 * s) for s in (1, 2)}
            assert all(u.ok for u in st.upload(missions).values())
            st.arm([1, 2])
            st.start_missions([1, 2])
            st.watch_formation([1, 2, PEER], {**missions, PEER: []})
            st.formation.started_s = st.now_s()  # the start itself is the executor's to take
            end = clock.now_s() + 3.0
            while clock.now_s() < end:
                peer_heartbeat()
                st.pump(0.2)
            assert st.formation.failure is None
            peer.mav.statustext_send(M.MAV_SEVERITY_WARNING, b"Chain: dock with 1 timed out")
            assert st.run_until(lambda: st.formation.failure is not None, 5.0)
            assert st.formation.failure == "boat 9: Chain: dock with 1 timed out"
            # The real boats take LOITER, by their own heartbeats; the peer got the order too.
            assert st.run_until(lambda: all(st.fleet.boats[s].mode == "LOITER" for s in (1, 2)),
                                15.0)
            got = peer.recv_match(type="COMMAND_LONG", blocking=True, timeout=5.0,
                                  condition=f"COMMAND_LONG.target_system=={PEER} and "
                                            f"COMMAND_LONG.command=={M.MAV_CMD_DO_SET_MODE}")
            assert got is not None and got.param2 == M.ROVER_MODE_LOITER
            assert any("STOPPING" in e.text for e in st.events)
        finally:
            st.close()
            peer.close()
