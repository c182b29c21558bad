"""Property-based fuzzing of every message the vehicle handles (hypothesis).

Messages are built from pymavlink's own field lists with any value the wire can
carry (NaN, infinities, the extremes of every integer), packed by a GCS and parsed
off the wire, then handed to a whole vehicle. Properties: nothing escapes
`handle`, `update` or the autopilot's step; every command addressed to us or
broadcast gets exactly one COMMAND_ACK, others none; whatever is stored passes the
checks. `CORRAL_FUZZ_EXAMPLES` sets the number of examples (default: a CI slice).
"""

from __future__ import annotations

import os
import string

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot_bridge.dialect import mavlink as M
from mission.items import MissionResult, MissionType, check_item
from tests.unit.vehicle_harness import VehicleHarness, of_type

LONG_RUN = "CORRAL_FUZZ_EXAMPLES" in os.environ
EXAMPLES = int(os.environ.get("CORRAL_FUZZ_EXAMPLES", "30"))
# The CI slice draws the same inputs every run (derandomized, no example database);
# a long run (CORRAL_FUZZ_EXAMPLES=N) draws fresh ones.
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=not LONG_RUN, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

HANDLED = [M.MAVLink_command_long_message, M.MAVLink_command_int_message,
           M.MAVLink_param_set_message, M.MAVLink_param_request_read_message,
           M.MAVLink_param_request_list_message, M.MAVLink_mission_count_message,
           M.MAVLink_mission_item_int_message, M.MAVLink_mission_item_message,
           M.MAVLink_mission_request_list_message, M.MAVLink_mission_request_int_message,
           M.MAVLink_mission_request_message, M.MAVLink_mission_clear_all_message,
           M.MAVLink_mission_set_current_message, M.MAVLink_mission_ack_message,
           M.MAVLink_set_mode_message, M.MAVLink_timesync_message,
           M.MAVLink_manual_control_message, M.MAVLink_file_transfer_protocol_message]
COMMANDS = [M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_DO_SET_MODE,
            M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_CMD_MISSION_START,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_CHANGE_SPEED,
            M.MAV_CMD_DO_SET_HOME, M.MAV_CMD_DO_MOTOR_TEST, M.MAV_CMD_SET_MESSAGE_INTERVAL,
            M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            M.MAV_CMD_DO_SET_MISSION_CURRENT, M.MAV_CMD_GET_HOME_POSITION]
PARAM_NAMES = ["SYSID_THISMAV", "MAV_AUTOPILOT", "WP_SPEED", "WP_RADIUS", "ARMING_CHECK",
               "ARMING_GPS_SATS", "NOT_A_PARAM"]
SPECIAL_FLOATS = [float("nan"), float("inf"), float("-inf"), 0.0, -0.0, 1.0, -1.0, -2.0,
                  1e38, -1e38, 3.4e38, 1e-45]
INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
              "uint16_t": (0, 65535), "int32_t": (-(2**31), 2**31 - 1),
              "uint32_t": (0, 2**32 - 1), "int64_t": (-(2**63), 2**63 - 1),
              "uint64_t": (0, 2**64 - 1)}


def floats() -> st.SearchStrategy[float]:
    return st.sampled_from(SPECIAL_FLOATS) | st.floats(width=32)


def field(name: str, ftype: str, length: int) -> st.SearchStrategy:
    if ftype == "char":
        if name == "param_id":
            return st.sampled_from(PARAM_NAMES).map(str.encode) | st.binary(max_size=16)
        return st.text(string.ascii_letters, max_size=length).map(str.encode)
    if ftype == "float":
        base: st.SearchStrategy = floats()
    elif ftype == "double":
        base = st.sampled_from(SPECIAL_FLOATS) | st.floats()
    else:
        lo, hi = INT_RANGES[ftype]
        ints = st.integers(lo, hi)
        if name in ("target_system", "target", "target_component"):
            ints = st.sampled_from([0, 1, 2]) | ints
        elif name == "command":
            ints = st.sampled_from(COMMANDS) | ints
        elif name in ("seq", "count", "param_index", "mission_type", "frame", "type"):
            ints = st.integers(max(lo, -1), min(hi, 8)) | ints
        base = ints
    if length:
        return st.lists(base, min_size=length, max_size=length)
    return base


@st.composite
def messages(draw: st.DrawFn) -> object:
    cls = draw(st.sampled_from(HANDLED))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    values = [draw(field(n, t, lengths.get(n, 0)))
              for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)]
    return cls(*values)


def addressed_to_us(msg: object) -> bool:
    return (msg.target_system in (0, 1)  # type: ignore[attr-defined]
            and msg.target_component in (0, 1))  # type: ignore[attr-defined]


@FUZZ
@given(st.lists(st.tuples(messages(), st.sampled_from([0.0, 0.01, 0.3, 2.0])), max_size=12))
def test_no_message_sequence_escapes_and_each_command_gets_one_ack(seq: list) -> None:
    with VehicleHarness() as h:
        for msg, dt_s in seq:
            wire = h.frame(msg)
            if wire is None:  # pymavlink could not carry it (e.g. a text it cannot encode)
                continue
            out = h.deliver(msg, dt_s)
            h.world.step()
            h.autopilot.step()
            if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                acks = [a for a in of_type(out, "COMMAND_ACK") if a.command == msg.command]
                assert len(acks) == (1 if addressed_to_us(wire) else 0), (msg, acks)
        assert h.vehicle.commands.handler_errors == 0
        for mtype in MissionType:
            for stored in h.autopilot.missions.get(mtype):
                assert check_item(stored, mtype) is MissionResult.ACCEPTED
        for d in h.autopilot.params.defs:
            assert d.validate(h.autopilot.params.get(d.name)) == h.autopilot.params.get(d.name)
        assert h.vehicle.system_id == 1


@st.composite
def item_messages(draw: st.DrawFn, seq: int) -> object:
    return M.MAVLink_mission_item_int_message(
        1, 1, seq, draw(st.sampled_from([6, 2, 0, 3, 1])),
        draw(st.sampled_from([16, 17, 19, 20, 177, 178, 179])), 0, 1,
        draw(floats()), draw(floats()), draw(floats()), draw(floats()),
        draw(st.sampled_from([306190000, 0]) | st.integers(-(2**31), 2**31 - 1)),
        draw(st.sampled_from([-963390000, 0]) | st.integers(-(2**31), 2**31 - 1)),
        draw(floats()), 0)


@st.composite
def uploads(draw: st.DrawFn) -> list:
    n = draw(st.integers(1, 5))
    return [draw(item_messages(seq)) for seq in range(n)]


@FUZZ
@given(uploads())
def test_any_uploaded_mission_either_is_refused_with_an_ack_or_runs(items: list) -> None:
    """The issue's crash: upload, arm, start, run. No item may take the boat down."""
    with VehicleHarness() as h:
        out = h.deliver(M.MAVLink_mission_count_message(1, 1, len(items), 0))
        for m in items:
            out += h.deliver(m)
        assert of_type(out, "MISSION_ACK"), "every upload ends with a MISSION_ACK"
        ap = h.autopilot
        ap.params.set("ARMING_CHECK", 0)
        for _ in range(50):
            h.world.step()
            ap.step()
        if ap.arm(True).accepted:
            ap.start_mission()
        for _ in range(400):
            h.world.step()
            ap.step()
