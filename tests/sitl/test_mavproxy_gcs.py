"""MAVProxy, the ArduPilot world's ground station, flies `corral sim` under both identities."""

from __future__ import annotations

import math
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from mission.items import MissionItem
from tests.sitl.mavproxy import MavProxy
from tests.sitl.missions import lawnmower
from tests.sitl.sim_process import SimProcess


def write_wpl(path: Path, items: list[MissionItem]) -> None:
    """QGC WPL 110, the text format MAVProxy's `wp load` reads."""
    lines = ["QGC WPL 110"]
    for i in items:
        frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT if i.frame == 6 else i.frame
        p4 = 0.0 if math.isnan(i.param4) else i.param4
        lines.append("\t".join(str(v) for v in (
            i.seq, int(i.seq == 0), frame, i.command, i.param1, i.param2, i.param3, p4,
            i.x / 1e7, i.y / 1e7, i.z, 1)))
    path.write_text("\n".join(lines) + "\n")


def test_mavproxy_sets_params_uploads_and_flies_a_mission(state_dir: Path, port: int,
                                                          tmp_path: Path) -> None:
    items = lawnmower(6)
    write_wpl(tmp_path / "mission.txt", items)
    with SimProcess(state_dir, port, speedup=5.0):
        mp = MavProxy(port, tmp_path / "mavproxy")
        try:
            mp.expect(r"Received \d+ parameters", 20.0)
            mp.send("param set WP_RADIUS 2.5")
            mp.poll("param show WP_RADIUS", r"WP_RADIUS\s+2\.5")
            mp.send(f"wp load {tmp_path / 'mission.txt'}")
            mp.expect(r"MISSION_ACK: TYPE_MISSION: ACCEPTED")
            mp.send("mode LOITER")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            mp.expect(r"Mode LOITER")
            mp.send("arm throttle")
            mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
            mp.send("mode AUTO")
            mp.expect(r"Mode AUTO")
            mp.expect(r"Mission complete", 60.0)
            mp.send("disarm")
            mp.expect(r"Disarmed")
        finally:
            mp.close()


def test_mavproxy_reads_integer_params_under_ardupilot_identity(state_dir: Path, port: int,
                                                                tmp_path: Path) -> None:
    # Generic identity encodes parameters byte-wise, which MAVProxy does not decode;
    # a MAVProxy user sets MAV_AUTOPILOT = 3 (see the README) and gets C-cast values.
    (state_dir / "boat-1").mkdir(parents=True)
    (state_dir / "boat-1" / "params.parm").write_text("MAV_AUTOPILOT 3\n")
    with SimProcess(state_dir, port):
        mp = MavProxy(port, tmp_path / "mavproxy")
        try:
            mp.expect(r"Received \d+ parameters", 20.0)
            mp.send("param show SYSID_THISMAV")
            mp.expect(r"SYSID_THISMAV\s+1(\.0)?\s*$")
            mp.send("param set ARMING_GPS_SATS 5")
            mp.poll("param show ARMING_GPS_SATS", r"ARMING_GPS_SATS\s+5(\.0)?\s*$")
            mp.send("mode HOLD")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
        finally:
            mp.close()
