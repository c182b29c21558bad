"""A DroneCAN node on a python-can bus, stepped by its owner's loop on its owner's clock.

No thread and no timer of its own: `poll()` takes what the bus has, `tick()` sends what
is due (NodeStatus, request timeouts). Both the companion's boards and the simulator's
boards are such nodes, so the frames SITL exchanges are the frames a boat exchanges.
Bus errors propagate to the owner, which decides what a lost bus means.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
import dronecan
from dronecan import transport

from companion.can.bus import send_timeout_s
from companion.can.transfers import PRIORITY_DEFAULT, Reassembler, data_type, encode
from companion.clock import Clock

uavcan = dronecan.uavcan
log = logging.getLogger(__name__)

NODE_STATUS_PERIOD_S = 1.0  # the spec's upper bound is 1 s; 3 s of silence is offline
REQUEST_TIMEOUT_S = 1.0
POLL_MAX_FRAMES = 2000
"""Frames taken per poll at most: a babbling node cannot hold the loop."""
ECHO_MEMORY = 64
"""Frames sent remembered, to tell a bus's echo of ours from another node using our id."""

HEALTH_OK = uavcan.protocol.NodeStatus().HEALTH_OK
HEALTH_WARNING = uavcan.protocol.NodeStatus().HEALTH_WARNING
HEALTH_ERROR = uavcan.protocol.NodeStatus().HEALTH_ERROR
MODE_OPERATIONAL = uavcan.protocol.NodeStatus().MODE_OPERATIONAL


@dataclass
class NodeCounters:
    frames_rx: int = 0
    frames_tx: int = 0
    error_frames: int = 0
    """Error frames the controller reported (socketcan delivers them as messages)."""
    tx_dropped: int = 0
    """Frames the adapter refused (its transmit queue full, as when bus-off)."""
    transfers_rx: int = 0
    ignored: int = 0
    """Valid transfers of types nobody here handles."""
    handler_errors: int = 0
    """Transfers whose handler raised: dropped, and each data type's first logged with
    its traceback (a decoded payload can still hold what a handler did not expect)."""
    id_collisions: int = 0
    """Frames with our node id that are not echoes of ours: another node uses the id.
    They are dropped (whoever sent them is not us)."""


@dataclass
class _Pending:
    dtid: int
    dest: int
    transfer_id: int
    deadline_s: float
    on_response: Callable[[Any | None], None]


class CanNode:
    def __init__(self, bus: can.BusABC | None, node_id: int, clock: Clock, name: str,
                 log: can.Listener | None = None,
                 on_error_frame: Callable[[can.Message], None] | None = None) -> None:
        """`log` gets every frame in and out; `on_error_frame` every error frame."""
        if not 1 <= node_id <= 127:
            raise ValueError(f"DroneCAN node id must be 1..127, not {node_id}")
        self.bus = bus
        self.node_id = node_id
        self.clock = clock
        self.name = name
        self.log = log
        self.on_error_frame = on_error_frame
        self.health = HEALTH_OK
        self.mode = MODE_OPERATIONAL
        self.counters = NodeCounters()
        self.reassembler = Reassembler()
        self._start_s = clock.now_s()
        self._next_status_s = self._start_s
        self._transfer_ids: dict[tuple[int, int | None], int] = {}
        self._handlers: dict[tuple[int, bool], Callable[[transport.Transfer], Any]] = {}
        self._pending: list[_Pending] = []
        self._sent: deque[tuple[int, bytes]] = deque(maxlen=ECHO_MEMORY)
        self._handler_failed: set[int] = set()
        self.serve(uavcan.protocol.GetNodeInfo, self._node_info)

    # ------------------------------------------------------------ handlers
    def subscribe(self, dtype: Any, handler: Callable[[transport.Transfer], None]) -> None:
        """`handler(transfer)` for every broadcast of message type `dtype`."""
        self._handlers[(dtype.default_dtid, False)] = handler

    def serve(self, dtype: Any, handler: Callable[[transport.Transfer], Any]) -> None:
        """`handler(request_transfer)` returns the response payload for service `dtype`."""
        self._handlers[(dtype.default_dtid, True)] = handler

    # ---------------------------------------------------------------- send
    def broadcast(self, payload: Any, priority: int = PRIORITY_DEFAULT) -> None:
        dtid = data_type(payload).default_dtid
        self._send(encode(payload, self.node_id, self._next_tid(dtid, None), priority))

    def request(self, payload: Any, dest_node_id: int,
                on_response: Callable[[Any | None], None]) -> None:
        """`on_response(payload)` on the reply, or `on_response(None)` after a timeout."""
        dtid = data_type(payload).default_dtid
        tid = self._next_tid(dtid, dest_node_id)
        self._send(encode(payload, self.node_id, tid, PRIORITY_DEFAULT, dest_node_id,
                          request=True))
        self._pending.append(_Pending(dtid, dest_node_id, tid,
                                      self.clock.now_s() + REQUEST_TIMEOUT_S, on_response))

    def _next_tid(self, dtid: int, dest: int | None) -> int:
        tid = self._transfer_ids.get((dtid, dest), 0)
        self._transfer_ids[(dtid, dest)] = (tid + 1) & 0x1F
        return tid

    def send_frames(self, frames: list[can.Message]) -> None:
        """Raw frames (the simulator's garbage fault uses this)."""
        self._send(frames)

    def _send(self, frames: list[can.Message]) -> None:
        if self.bus is None:
            return
        now = self.clock.now_s()
        timeout_s = send_timeout_s(self.bus)
        for msg in frames:
            try:
                self.bus.send(msg, timeout=timeout_s)
            except can.CanOperationError as e:
                if _is_tx_full(e):
                    self.counters.tx_dropped += 1
                    continue
                raise
            self.counters.frames_tx += 1
            self._sent.append((msg.arbitration_id, bytes(msg.data)))
            if self.log is not None:
                msg.timestamp = now
                msg.is_rx = False
                self.log.on_message_received(msg)

    # ---------------------------------------------------------------- loop
    def poll(self, max_frames: int = POLL_MAX_FRAMES) -> int:
        """Take and dispatch what the bus holds now; returns the frames taken."""
        if self.bus is None:
            return 0
        now = self.clock.now_s()
        taken = 0
        while taken < max_frames:
            msg = self.bus.recv(0.0)
            if msg is None:
                break
            taken += 1
            if self.log is not None:
                msg.timestamp = now
                self.log.on_message_received(msg)
            self.feed(msg, now)
        return taken

    def feed(self, msg: can.Message, now_s: float) -> None:
        """One received frame: counted, reassembled, dispatched when a transfer completes."""
        self.counters.frames_rx += 1
        if msg.is_error_frame:
            self.counters.error_frames += 1
            if self.on_error_frame is not None:
                self.on_error_frame(msg)
            return
        if msg.is_extended_id and msg.arbitration_id & 0x7F == self.node_id:
            key = (msg.arbitration_id, bytes(msg.data))
            if key in self._sent:
                self._sent.remove(key)  # our own frame echoed (udp_multicast loops back)
            else:
                self.counters.id_collisions += 1
            return
        transfer = self.reassembler.feed(msg, now_s)
        if transfer is None:
            return
        try:
            self._dispatch(transfer)
        except (can.CanError, OSError):
            raise  # a response that could not be sent: the bus's owner decides
        except Exception:
            self.counters.handler_errors += 1
            if transfer.data_type_id not in self._handler_failed:
                self._handler_failed.add(transfer.data_type_id)
                log.exception("CAN node %d: handler for data type %d from node %d failed",
                              self.node_id, transfer.data_type_id, transfer.source_node_id)

    def tick(self) -> None:
        """NodeStatus when due, and the timeouts of unanswered requests."""
        now = self.clock.now_s()
        if now + 1e-9 >= self._next_status_s:
            self._next_status_s += NODE_STATUS_PERIOD_S
            if self._next_status_s < now:
                self._next_status_s = now + NODE_STATUS_PERIOD_S
            self.broadcast(self.node_status())
        if self._pending:
            expired = [p for p in self._pending if now >= p.deadline_s]
            if expired:
                self._pending = [p for p in self._pending if now < p.deadline_s]
                for p in expired:
                    p.on_response(None)

    def node_status(self) -> Any:
        return uavcan.protocol.NodeStatus(
            uptime_sec=int(self.clock.now_s() - self._start_s), health=self.health,
            mode=self.mode, sub_mode=0, vendor_specific_status_code=0)

    def _node_info(self, _request: transport.Transfer) -> Any:
        info = uavcan.protocol.GetNodeInfo.Response()
        info.status = self.node_status()
        info.name = self.name
        return info

    def _dispatch(self, t: transport.Transfer) -> None:
        self.counters.transfers_rx += 1
        if t.service_not_message:
            if t.dest_node_id != self.node_id:
                return  # someone else's conversation
            if not t.request_not_response:
                self._response(t)
                return
            handler = self._handlers.get((t.data_type_id, True))
            if handler is None:
                self.counters.ignored += 1
                return
            response = handler(t)
            if response is not None:
                self._send(encode(response, self.node_id, t.transfer_id, t.transfer_priority,
                                  t.source_node_id, request=False))
            return
        handler = self._handlers.get((t.data_type_id, False))
        if handler is None:
            self.counters.ignored += 1
            return
        handler(t)

    def _response(self, t: transport.Transfer) -> None:
        for i, p in enumerate(self._pending):
            if (p.dtid, p.dest, p.transfer_id) == (t.data_type_id, t.source_node_id,
                                                   t.transfer_id):
                del self._pending[i]
                p.on_response(t.payload)
                return
        self.counters.ignored += 1


def _is_tx_full(e: can.CanOperationError) -> bool:
    import errno

    return getattr(e, "error_code", None) == errno.ENOBUFS or "buffer full" in str(e).lower()
