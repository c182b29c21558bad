"""A mission flown through the CAN path: `corral sim --can` puts the boat's boards on a CAN
bus as DroneCAN nodes, so every reading and every thruster command crosses the real
driver (`companion.can`) as CAN frames; a pymavlink GCS flies it as it flies any boat."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import can
import dronecan
import pytest

from autopilot_bridge.dialect import mavlink as M
from mission.gcs_client import Gcs
from tests.sitl.missions import lawnmower
from tests.sitl.sim_process import SimProcess, free_udp_port

RAW_COMMAND_DTID = dronecan.uavcan.equipment.esc.RawCommand.default_dtid
FIX2_DTID = dronecan.uavcan.equipment.gnss.Fix2.default_dtid


@pytest.fixture
def can_sim(tmp_path: Path) -> Iterator[tuple[SimProcess, Gcs, Path]]:
    port = free_udp_port()
    tlog = tmp_path / "flight.tlog"
    proc = SimProcess(tmp_path / "state", port, tlog=tlog)
    proc.args.append("--can")
    with proc:
        gcs = Gcs(port)
        assert gcs.heartbeat(15.0) is not None, proc.log()
        assert gcs.wait_ready(), proc.log()
        yield proc, gcs, tmp_path / "flight.can.log"
        gcs.close()


def test_flies_a_mission_with_its_boards_on_the_can_bus(can_sim) -> None:  # type: ignore[no-untyped-def]
    proc, gcs, bus_log = can_sim
    items = lawnmower(4)
    assert gcs.upload(items) == M.MAV_MISSION_ACCEPTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    mark = gcs.mark()
    assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    last_seq = len(items) - 1
    assert gcs.recv("MISSION_ITEM_REACHED", 90.0, lambda m: m.seq == last_seq, since=mark), \
        proc.log()
    reached = [m.seq for m in gcs.history[mark:] if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == list(range(len(items)))
    texts = [m.text for m in gcs.history if m.get_type() == "STATUSTEXT"]
    assert "CAN node 20: org.corral.sim.gnss" in texts  # discovered by GetNodeInfo
    status = gcs.recv("SYS_STATUS", 3.0)
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    proc.stop()
    # The bus log beside the tlog: the fixes in and the thruster commands out were frames.
    dtids = {(m.arbitration_id >> 8) & 0xFFFF for m in can.LogReader(bus_log)
             if not m.arbitration_id & 0x80}
    assert {RAW_COMMAND_DTID, FIX2_DTID} <= dtids
