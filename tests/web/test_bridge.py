"""The bridge without a browser: the simulator's ground truth (booms, oil) brought into
the page's metres, and a station that another program pumps (`corral demo --web`) shown
read-only over real HTTP."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

from companion.clock import WallClock
from companion.geo import LocalFrame
from mission.station.link import FleetLink
from mission.station.station import Station
from mission.station.web.bridge import StationBridge
from mission.station.web.server import serve_in_background
from tests.sitl.sim_process import free_udp_port
from tests.web.harness import MavlinkFleet

ORIGIN = (30.6190, -96.3390)


def test_booms_and_oil_from_the_recording_in_the_pages_metres(tmp_path: Path) -> None:
    # The map's reference 10 m north and 20 m east of the simulator's origin: a point
    # the recording puts at east e, north n is on the page at (e - 20, n - 10).
    ref = LocalFrame(*ORIGIN).to_lat_lon(10.0, 20.0)
    (tmp_path / "meta.json").write_text(json.dumps({"origin_lat_lon_deg": list(ORIGIN)}))
    boom = {"giver": 1, "receiver": 2, "deployed_m": 3.5, "length_m": 10.0,
            "points_en_m": [[20.0, 10.0], [23.0, 14.0]]}
    lines = [json.dumps({"t": 1.0, "booms": []}),
             json.dumps({"t": 5.0, "booms": [boom], "oil_en_m": [[21.0, 11.0], [19.0, 9.0]],
                         "ring_closed": False, "contained_fraction": 0.0})]
    bridge = StationBridge.open(f"udpin:127.0.0.1:{free_udp_port()}", reference=ref,
                                truth_dir=tmp_path)
    try:
        assert bridge.truth is not None
        assert not bridge.truth.poll()  # no formation.jsonl yet
        with open(tmp_path / "formation.jsonl", "w") as f:
            f.write(lines[0] + "\n" + lines[1][:30])  # the sim is half-way through a line
        assert bridge.truth.poll() and bridge.truth.booms == []
        with open(tmp_path / "formation.jsonl", "a") as f:
            f.write(lines[1][30:] + "\n")
        assert bridge.truth.poll()
        t = bridge._truth_payload()
    finally:
        bridge.stop()
    assert t["booms"][0]["giver"] == 1 and t["booms"][0]["receiver"] == 2
    assert t["booms"][0]["points"] == [pytest.approx([0.0, 0.0], abs=0.011),
                                       pytest.approx([3.0, 4.0], abs=0.011)]
    assert t["oil"] == [pytest.approx([1.0, 1.0], abs=0.011),
                        pytest.approx([-1.0, -1.0], abs=0.011)]
    assert t["ring_closed"] is False and t["contained_fraction"] == 0.0


def test_a_station_pumped_elsewhere_is_shown_read_only(tmp_path: Path) -> None:
    port = free_udp_port()
    station = Station(FleetLink(f"udpin:127.0.0.1:{port}"))
    web = serve_in_background(station, token="demo-token-1234", reference=ORIGIN)
    fleet = MavlinkFleet(port, 3, ORIGIN).start()
    clock = WallClock()
    try:
        end = clock.now_s() + 3.0
        while clock.now_s() < end:  # the "demo" pumps its own station
            station.pump(0.05)
        with urllib.request.urlopen(web.url + "api/state", timeout=5) as r:
            state = json.loads(r.read())
        assert [b["system_id"] for b in state["boats"]] == [1, 2, 3]
        assert state["commands_open"] is False
        n, e = fleet.position_ne_m(2, state["boats"][1]["boot_s"])
        assert state["boats"][1]["en_m"] == pytest.approx([e, n], abs=0.03)
        req = urllib.request.Request(
            web.url + "api/command", method="POST",
            data=json.dumps({"command": "arm", "confirmed": True}).encode(),
            headers={"Authorization": "Bearer demo-token-1234",
                     "Content-Type": "application/json"})
        with pytest.raises(urllib.error.HTTPError) as e_info:
            urllib.request.urlopen(req, timeout=5)
        assert e_info.value.code == 409
        assert "only watches" in json.loads(e_info.value.read())["text"]
        assert not station.commands
    finally:
        fleet.stop()
        web.stop()
        station.close()


def test_a_recall_does_not_wait_for_the_command_running() -> None:
    """Both to boats nobody answers for (each waits out the station's retries): the
    recall, sent second, is said, sent and finished while the arm still waits."""
    bridge = StationBridge.open(f"udpin:127.0.0.1:{free_udp_port()}").start()
    clock = WallClock()
    done: list[tuple[str, float]] = []
    try:
        bridge.submit("arm", {"system_ids": [8]}, "ana@test", "c1",
                      lambda r: done.append((r["command"], clock.now_s())))
        clock.sleep_s(0.5)
        assert bridge.state()["busy"] == "arm"
        bridge.submit("recall", {"system_ids": [9]}, "ana@test", "c1",
                      lambda r: done.append((r["command"], clock.now_s())))
        end = clock.now_s() + 30.0
        while len(done) < 2 and clock.now_s() < end:
            clock.sleep_s(0.1)
        texts = [e["text"] for e in bridge.history]
    finally:
        bridge.stop()
    assert [c for c, _ in done] == ["recall", "arm"]
    said = [t for t in texts if t.startswith("ana@test")]
    assert said[:2] == ["ana@test: arm [8]", "ana@test: RECALL [9]: RTL"]
