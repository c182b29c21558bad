"""A pymavlink ground station with the key flies `corral sim` over a signed link.

The key sits in the boat's store (`signing.key` in its state directory) before the
simulator starts, as an operator would put it there; the ground station signs with
pymavlink's own `setup_signing`, and its parser checks every frame the boat sends.
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.signing import KEY_FILE
from companion.autopilot import FORCE_MAGIC
from companion.modes import Mode
from mission.gcs_client import Gcs
from tests.sitl.missions import lawnmower
from tests.sitl.sim_process import SimProcess

KEY = hashlib.sha256(b"corral signing test").digest()


def test_signed_gcs_flies_a_mission_while_unsigned_commands_are_refused(
        state_dir: Path, port: int) -> None:
    boat_dir = state_dir / "boat-1"
    boat_dir.mkdir(parents=True)
    (boat_dir / KEY_FILE).write_text("passphrase: corral signing test\n")
    items = lawnmower(6)
    with SimProcess(state_dir, port) as proc:
        g = Gcs(port)
        try:
            hb = g.heartbeat(15.0)  # a listener without the key still hears the boat
            assert hb is not None, proc.log()
            assert hb.get_signed() is False  # no key here, so nothing was checked
            assert g.wait_ready(), proc.log()
            # Turning signing on is not a risk, so an unsigned GCS may (turning it off is).
            one = struct.unpack("<f", struct.pack("<i", 1))[0]  # byte-wise INT32 encoding
            echo = g.set_param("SIGN_REQUIRE", one, M.MAV_PARAM_TYPE_INT32)
            assert echo is not None and struct.pack("<f", echo.param_value) == struct.pack(
                "<i", 1)
            assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_MAGIC,
                             timeout_s=1.5) is None  # unsigned ARM: ignored, not even ACKed
            hb = g.heartbeat(3.0)
            assert hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED

            g.conn.setup_signing(KEY, sign_outgoing=True)  # from now on every frame checked
            assert g.upload(items) == M.MAV_MISSION_ACCEPTED, proc.log()
            assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            mark = g.mark()
            assert g.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
            last_seq = len(items) - 1
            assert g.recv("MISSION_ITEM_REACHED", 60.0, lambda m: m.seq == last_seq, since=mark)
            reached = [m.seq for m in g.history[mark:] if m.get_type() == "MISSION_ITEM_REACHED"]
            assert reached == list(range(len(items)))
            assert all(m.get_signed() for m in g.history[mark:])
            hb = g.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.AUTO)
            assert hb is not None and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            assert g.mav.signing.badsig_count == 0 and g.mav.signing.goodsig_count > 10
        finally:
            g.close()


def test_mavsdk_without_the_key_watches_a_boat_that_requires_signing_but_cannot_arm_it(
        state_dir: Path, port: int) -> None:
    """MAVSDK 4.x has no signing API: an unsigned listener, as `SIGN_UNSIGNED_RO` allows."""
    from mavsdk.plugins.action import Action, ActionError, ActionResult
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry

    from params import ParamStore
    from params.catalog import all_params
    from tests.sitl.mavsdk_gcs import mavsdk_on
    from tests.sitl.sim_process import wait_until

    boat_dir = state_dir / "boat-1"
    boat_dir.mkdir(parents=True)
    (boat_dir / KEY_FILE).write_text(KEY.hex() + "\n")
    ParamStore(all_params(), boat_dir / "params.parm").set("SIGN_REQUIRE", 1)
    with SimProcess(state_dir, port) as proc, mavsdk_on(port) as m:
        system = m.first_autopilot(15.0)
        assert system is not None, proc.log()
        telemetry = Telemetry(system)
        assert wait_until(lambda: telemetry.position().latitude_deg != 0.0, 10.0)
        assert Param(system).get_param_int("SIGN_REQUIRE") == 1  # reads are answered
        assert wait_until(lambda: telemetry.health().is_armable, 15.0), proc.log()
        result = None
        try:
            Action(system).arm()
        except ActionError as e:
            result = e.result
        # Not DENIED (the boat is ready): no COMMAND_ACK ever comes, so MAVSDK times out.
        assert result == ActionResult.TIMEOUT and not telemetry.armed()
