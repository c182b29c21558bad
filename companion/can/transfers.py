"""DroneCAN transfers to CAN frames and back, with no I/O (the h11 shape).

The dronecan package owns the DSDL types, the bit packing, the CAN ID layout and the
tail-byte rules (`dronecan.transport.Transfer`); this module adds what a receiver on a
noisy bus needs beside it: a bounded reassembler, and a verdict on every frame, so that
garbage is counted and never raises into the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import can
import dronecan
from dronecan import transport

MAX_OPEN_TRANSFERS = 64
"""Multi-frame transfers being reassembled at once; beyond this the oldest is dropped
(a node that starts transfers and never ends them cannot grow our memory)."""

MAX_TRANSFER_FRAMES = 64
"""Frames of one transfer at most: libuavcan's largest payload, 439 bytes, plus the
2-byte CRC is 63 frames of 7 bytes. A transfer that goes on past this is dropped, so a
node that never sends the end frame cannot grow our memory either."""

PRIORITY_DEFAULT = 16  # the middle of DroneCAN's 0 (highest) .. 31 (lowest)
PRIORITY_HIGH = 8  # actuator commands


def data_type(payload: Any) -> Any:
    return dronecan.get_dronecan_data_type(payload)


def encode(payload: Any, source_node_id: int, transfer_id: int,
           priority: int = PRIORITY_DEFAULT, dest_node_id: int | None = None,
           request: bool = False) -> list[can.Message]:
    """The frames of one transfer: a broadcast, or a service request/response to a node."""
    t = transport.Transfer(payload=payload, source_node_id=source_node_id,
                           dest_node_id=dest_node_id, transfer_id=transfer_id & 0x1F,
                           transfer_priority=priority,
                           service_not_message=dest_node_id is not None,
                           request_not_response=request)
    return [can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True)
            for f in t.to_frames()]


@dataclass
class Reassembler:
    """Frames in, complete transfers out; everything else counted as garbage."""

    garbage_frames: int = 0
    """Frames that belong to no valid transfer: standard IDs, empty frames, continuations
    with no start, and transfers that fail the tail, CRC or DSDL checks."""

    def __post_init__(self) -> None:
        self._open: dict[tuple[int, int], list[transport.Frame]] = {}

    def feed(self, msg: can.Message, time_s: float) -> transport.Transfer | None:
        """The transfer `msg` completes, or None (incomplete, or garbage: counted)."""
        if not msg.is_extended_id or msg.is_remote_frame or not msg.data:
            self.garbage_frames += 1
            return None
        frame = transport.Frame(msg.arbitration_id, msg.data, time_s, time_s)
        key = frame.transfer_key
        tail = frame.bytes[-1]
        start, end = bool(tail & 0x80), bool(tail & 0x40)
        if start:
            if key in self._open:  # restarted: what we had of it was never finished
                self.garbage_frames += len(self._open.pop(key))
            if end:
                return self._complete([frame])
            if len(self._open) >= MAX_OPEN_TRANSFERS:
                oldest = next(iter(self._open))
                self.garbage_frames += len(self._open.pop(oldest))
            self._open[key] = [frame]
            return None
        frames = self._open.get(key)
        if frames is None:
            self.garbage_frames += 1
            return None
        frames.append(frame)
        if len(frames) > MAX_TRANSFER_FRAMES:
            del self._open[key]
            self.garbage_frames += len(frames)
            return None
        if not end:
            return None
        del self._open[key]
        return self._complete(frames)

    def _complete(self, frames: list[transport.Frame]) -> transport.Transfer | None:
        t = transport.Transfer()
        try:
            t.from_frames(frames)
        except Exception:  # TransferError, and whatever a random payload makes DSDL raise
            self.garbage_frames += len(frames)
            return None
        return t
