"""PARAM_SET: addressed to one boat, read by the declared type, echoed whatever happens."""

from __future__ import annotations

import struct

from pymavlink.generator.mavcrc import x25crc

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.param_service import ParamService
from params import ParamDef, ParamStore, ParamType
from params.catalog import all_params

GCS = M.MAVLink(None, srcSystem=255, srcComponent=190)


class Service:
    def __init__(self, bytewise: bool = True, defs: list[ParamDef] | None = None) -> None:
        self.sent: list = []
        self.texts: list[str] = []
        self.store = ParamStore(defs or all_params())
        self.service = ParamService(self.store, 1, 1, bytewise, self.sent.append,
                                    lambda sev, text: self.texts.append(text))

    def deliver(self, frame: bytes) -> list:
        before = len(self.sent)
        self.service.handle(M.MAVLink(None).parse_char(frame), 0.0)
        return self.sent[before:]


def param_set(name: str, value: float, ptype: int, target: int = 1) -> bytes:
    return M.MAVLink_param_set_message(target, 1, name.encode(), value, ptype).pack(GCS)


def int_bits(v: int) -> float:
    return struct.unpack("<f", struct.pack("<i", v))[0]


def test_broadcast_param_set_changes_no_boat_and_never_its_id() -> None:
    s = Service()
    out = s.deliver(param_set("SYSID_THISMAV", int_bits(7), M.MAV_PARAM_TYPE_INT32, target=0))
    assert s.store.get("SYSID_THISMAV") == 1
    assert [(m.param_id, struct.unpack("<i", struct.pack("<f", m.param_value))[0])
            for m in out] == [("SYSID_THISMAV", 1)]  # the unchanged value, echoed
    assert s.texts and "ignored" in s.texts[0]


def test_addressed_param_set_still_applies() -> None:
    s = Service()
    s.deliver(param_set("ARMING_GPS_SATS", int_bits(5), M.MAV_PARAM_TYPE_INT32))
    assert s.store.get("ARMING_GPS_SATS") == 5


def test_real32_for_an_integer_parameter_is_refused_under_bytewise_encoding() -> None:
    s = Service(bytewise=True)
    out = s.deliver(param_set("ARMING_GPS_SATS", 5.0, M.MAV_PARAM_TYPE_REAL32))
    assert s.store.get("ARMING_GPS_SATS") == 6
    assert len(out) == 1 and out[0].param_type == M.MAV_PARAM_TYPE_INT32
    assert "REAL32" in s.texts[0] and "INT32" in s.texts[0]


def test_int32_for_a_real_parameter_is_refused_under_bytewise_encoding() -> None:
    s = Service(bytewise=True)
    s.deliver(param_set("WP_RADIUS", int_bits(3), M.MAV_PARAM_TYPE_INT32))
    assert s.store.get("WP_RADIUS") == 2.0 and s.texts


def test_c_cast_encoding_reads_the_float_whatever_the_type_says_as_ardupilot_does() -> None:
    s = Service(bytewise=False)
    s.deliver(param_set("ARMING_GPS_SATS", 5.0, M.MAV_PARAM_TYPE_REAL32))
    assert s.store.get("ARMING_GPS_SATS") == 5
    s.deliver(param_set("ARMING_GPS_SATS", 4.5, M.MAV_PARAM_TYPE_REAL32))
    assert s.store.get("ARMING_GPS_SATS") == 5  # not an integer: refused, old value kept


def test_an_unknown_param_type_is_refused() -> None:
    s = Service(bytewise=False)
    out = s.deliver(param_set("WP_RADIUS", 3.0, 77))
    assert s.store.get("WP_RADIUS") == 2.0 and len(out) == 1 and s.texts


def test_integer_bits_that_decode_out_of_range_are_refused() -> None:
    s = Service(bytewise=True)
    s.deliver(param_set("ARMING_GPS_SATS", int_bits(1000), M.MAV_PARAM_TYPE_INT32))
    s.deliver(param_set("WP_RADIUS", float("nan"), M.MAV_PARAM_TYPE_REAL32))
    assert s.store.get("ARMING_GPS_SATS") == 6 and s.store.get("WP_RADIUS") == 2.0
    assert len(s.texts) == 2


def frame_with_value_bytes(name: str, raw: bytes, ptype: int) -> bytes:
    """A PARAM_SET whose value field holds exactly `raw`, as a C GCS would send it."""
    frame = bytearray(param_set(name, 0.0, ptype))
    frame[10:14] = raw
    crc = x25crc(bytes(frame[1:-2]))
    crc.accumulate(bytes([M.MAVLink_param_set_message.crc_extra]))
    frame[-2:] = struct.pack("<H", crc.crc)
    return bytes(frame)


def test_integer_whose_bits_are_a_signalling_nan_keeps_its_value() -> None:
    """-5000000 as INT32 bits is a float32 sNaN; through a Python float it became -805696."""
    wide = ParamDef("OFFSET_CM", ParamType.INT32, 0, -10_000_000, 10_000_000, "",
                    "A wide integer.")
    s = Service(bytewise=True, defs=[wide])
    s.deliver(frame_with_value_bytes("OFFSET_CM", struct.pack("<i", -5_000_000),
                                     M.MAV_PARAM_TYPE_INT32))
    assert s.store.get("OFFSET_CM") == -5_000_000


def test_a_fast_link_gets_the_whole_catalogue_in_one_burst() -> None:
    """With ~100 parameters, a burst capped at 64 left the rest for the next loop tick:
    10 ms of a 0.4 ms download at real time."""
    from tests.unit.vehicle_harness import VehicleHarness

    with VehicleHarness() as h:
        out = h.deliver(M.MAVLink_param_request_list_message(1, 1))
        values = [m for m in out if m.get_type() == "PARAM_VALUE"]
        assert len(all_params()) > 64
        assert len(values) == len(all_params())
