"""The MAVLink parameter microservice over a `ParamStore`.

Listing is paced by a token bucket so a full download does not flood a slow radio;
sets are validated, persisted and always echoed; a refused set echoes the old
value and says why in a STATUSTEXT.

A PARAM_SET must name this system: a broadcast one (target system 0) is refused,
as PX4 does, because one GCS click would otherwise change every boat on the
network at once — and a broadcast SYSID_THISMAV would give them all the same id.
Reads and listings may be broadcast. A set must carry the parameter's declared
MAV_PARAM_TYPE under byte-wise encoding, where the type says how to read the four
bytes; under C-cast encoding the float is the value whatever the type says, as
ArduPilot reads it, so only the value is checked.
"""

from __future__ import annotations

import logging
import math
import struct
from collections import deque
from collections.abc import Callable

from autopilot_bridge.dialect import mavlink
from params import Notice, ParamError, ParamStore, ParamType, StateWriteError

PARAM_VALUE_BYTES = 37  # a MAVLink 2 PARAM_VALUE frame with the id untrimmed
FAST_LINK_MSGS_S = 4000.0
BURST_MAX_MSGS = 256.0
"""The most PARAM_VALUEs sent in one go (≈10 kB, well inside a UDP socket's buffer): a
fast link gets the whole catalogue at once instead of waiting a loop tick per 64."""
BURST_WINDOW_S = 0.05
"""A burst is this much of the link's pace."""


def encode_value(value: float, ptype: ParamType, bytewise: bool) -> float:
    if ptype is ParamType.INT32 and bytewise:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


_SIGNED_INT_TYPES = frozenset({mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16,
                               mavlink.MAV_PARAM_TYPE_INT32})
_UNSIGNED_INT_TYPES = frozenset({mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_UINT16,
                                 mavlink.MAV_PARAM_TYPE_UINT32})


def decode_value(wire: float | bytes, mav_type: int, ptype: ParamType, bytewise: bool) -> float:
    """The value a PARAM_SET carries: byte-wise integers are their bits in the float.

    `wire` is best the field's four bytes as received: a float32 whose bits are a
    signalling NaN (e.g. the INT32 -5000000) changes bits on its way through a
    Python float.
    """
    raw = wire if isinstance(wire, bytes) else struct.pack("<f", wire)
    if bytewise and mav_type in _SIGNED_INT_TYPES | _UNSIGNED_INT_TYPES:
        fmt = "<I" if mav_type in _UNSIGNED_INT_TYPES else "<i"
        return float(struct.unpack(fmt, raw)[0])
    return float(struct.unpack("<f", raw)[0])


def wire_value_bytes(msg: object) -> bytes | float:
    """PARAM_SET.param_value's four bytes as they came off the wire, when known.

    param_value is the first payload field (the largest type goes first); a
    MAVLink 2 frame may have trimmed trailing zero bytes.
    """
    try:
        buf = bytes(msg.get_msgbuf())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        return msg.param_value  # type: ignore[attr-defined]
    header = 10 if buf[:1] == b"\xfd" else 6
    if len(buf) < header + 2:
        return msg.param_value  # type: ignore[attr-defined]
    payload_len = buf[1]
    return buf[header:header + min(4, payload_len)].ljust(4, b"\x00")


_MAV_TYPE = {ParamType.INT32: mavlink.MAV_PARAM_TYPE_INT32,
             ParamType.REAL32: mavlink.MAV_PARAM_TYPE_REAL32}
_NUMERIC_TYPES = _SIGNED_INT_TYPES | _UNSIGNED_INT_TYPES | {mavlink.MAV_PARAM_TYPE_REAL32}


class ParamService:
    def __init__(self, store: ParamStore, system_id: int, component_id: int, bytewise: bool,
                 send: Callable[[object], None], statustext: Callable[[int, str], None]) -> None:
        self.store = store
        self.system_id = system_id
        self.component_id = component_id
        self.bytewise = bytewise
        self._send = send
        self._statustext = statustext
        self._queue: deque[int] = deque()
        self._tokens = 0.0
        self._last_s: float | None = None
        self.rate_msgs_s = FAST_LINK_MSGS_S
        self.say_notices()

    def say_notices(self) -> None:
        """What went wrong with the parameter file on start: at boot and on every listing."""
        for n in self.store.notices:
            self._statustext(notice_severity(n), n.short)

    def set_link_capacity(self, bytes_per_s: float | None) -> None:
        """Pace at half the slowest link's capacity, leaving room for telemetry."""
        if bytes_per_s:
            self.rate_msgs_s = 0.5 * bytes_per_s / PARAM_VALUE_BYTES

    def addressed(self, msg: object) -> bool:
        return (msg.target_system in (0, self.system_id)  # type: ignore[attr-defined]
                and msg.target_component in (0, self.component_id))  # type: ignore[attr-defined]

    def handle(self, msg: object, now_s: float) -> bool:
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return False
        if not self.addressed(msg):
            return True
        if kind == "PARAM_SET" and msg.target_system != self.system_id:  # type: ignore[attr-defined]
            self._refuse_broadcast_set(msg)
            return True
        if kind == "PARAM_REQUEST_LIST":
            self.say_notices()  # a GCS that connects later lists parameters first
            self._queue = deque(range(len(self.store)))
            self._last_s = None
            self.update(now_s)
        elif kind == "PARAM_REQUEST_READ":
            self._read(msg)
        else:
            self._set(msg)
        return True

    def update(self, now_s: float) -> None:
        """Send what the pace allows of a listing in progress."""
        if not self._queue:
            return
        if self._last_s is None:
            self._tokens = min(BURST_MAX_MSGS, self.rate_msgs_s * BURST_WINDOW_S) or 1.0
        else:
            self._tokens = min(BURST_MAX_MSGS,
                               self._tokens + (now_s - self._last_s) * self.rate_msgs_s)
        self._last_s = now_s
        while self._queue and self._tokens >= 1.0:
            self._send_index(self._queue.popleft())
            self._tokens -= 1.0

    @property
    def listing(self) -> bool:
        return bool(self._queue)

    def _read(self, msg: object) -> None:
        index = msg.param_index  # type: ignore[attr-defined]
        if index >= 0:
            if index < len(self.store):
                self._send_index(index)
            return
        name = _param_name(msg.param_id)  # type: ignore[attr-defined]
        if name in self.store:
            self._send_index(self.store.index_of(name))

    def _set(self, msg: object) -> None:
        name = _param_name(msg.param_id)  # type: ignore[attr-defined]
        if name not in self.store:
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Param set: no parameter {name}")
            return
        d = self.store.definition(name)
        refusal = self._type_refusal(name, msg.param_type)  # type: ignore[attr-defined]
        if refusal is not None:
            self._send_index(self.store.index_of(name))
            self._statustext(mavlink.MAV_SEVERITY_ERROR, f"Param refused: {refusal}")
            return
        value = decode_value(wire_value_bytes(msg), msg.param_type, d.type,  # type: ignore[attr-defined]
                             self.bytewise)
        refusal = unsaved = None
        before = self.store.get(name)
        try:
            if math.isnan(value) or math.isinf(value):
                raise ParamError(f"{name}: {value} is not a finite number")
            self.store.set(name, value)
        except ParamError as e:
            refusal = str(e)
        except StateWriteError as e:  # not saved, so not changed: the echo says so
            unsaved = f"{name} unchanged: {e.reason}"
        self._send_index(self.store.index_of(name))  # always echo: the old value if refused
        if refusal is not None:
            self._statustext(mavlink.MAV_SEVERITY_ERROR, f"Param refused: {refusal}")
        elif unsaved is not None:
            self._statustext(mavlink.MAV_SEVERITY_ERROR, unsaved)
        elif d.reboot_required and self.store.get(name) != before:
            self._statustext(mavlink.MAV_SEVERITY_NOTICE, f"{name}: takes effect after reboot")

    def _type_refusal(self, name: str, mav_type: int) -> str | None:
        """Why a PARAM_SET's param_type cannot be read for this parameter, if it cannot."""
        declared = _MAV_TYPE[self.store.definition(name).type]
        if self.bytewise and mav_type != declared:
            return f"{name}: {_type_name(mav_type)} not {_type_name(declared)}"
        if mav_type not in _NUMERIC_TYPES:
            return f"{name}: type {_type_name(mav_type)}"
        return None

    def _refuse_broadcast_set(self, msg: object) -> None:
        name = _param_name(msg.param_id)  # type: ignore[attr-defined]
        if name in self.store:
            self._send_index(self.store.index_of(name))  # the unchanged value
        self._statustext(mavlink.MAV_SEVERITY_WARNING,
                         f"Param set to all ignored: target {self.system_id}")

    def _send_index(self, index: int) -> None:
        d = self.store.defs[index]
        wire = encode_value(self.store.get(d.name), d.type, self.bytewise)
        self._send(mavlink.MAVLink_param_value_message(
            d.name.encode(), wire, _MAV_TYPE[d.type], len(self.store), index))


def notice_severity(n: Notice) -> int:
    """The STATUSTEXT severity of a state-file notice (a `logging` level)."""
    if n.level >= logging.ERROR:
        return mavlink.MAV_SEVERITY_ERROR
    return mavlink.MAV_SEVERITY_WARNING if n.level >= logging.WARNING else mavlink.MAV_SEVERITY_INFO


def _param_name(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


def _type_name(mav_type: int) -> str:
    entry = mavlink.enums["MAV_PARAM_TYPE"].get(mav_type)
    return entry.name.removeprefix("MAV_PARAM_TYPE_") if entry else str(mav_type)
