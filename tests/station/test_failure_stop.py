"""A boat that fails its chain step: the station stops every boat and says why.

The boats' executor of the chain steps (which says "Chain: ..." on a failure) is another
branch; here the failing boat is a scripted MAVLink peer on the same UDP link beside real
`corral sim` boats, saying what chain-contract.md says a failing boat says."""

from __future__ import annotations

from pathlib import Path

from pymavlink import mavutil

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from mission.station.link import FleetLink
from mission.station.station import Station
from tests.sitl.sim_process import SimProcess, free_udp_port
from tests.station.conftest import hand_mission

PEER = 9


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
