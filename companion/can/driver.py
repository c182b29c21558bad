"""A python-can bus as a driver for the dronecan package's own `Node`.

The dronecan package ships a python-can driver that breaks on python-can >= 4.3 (it calls
`flush_tx_buffer`, which raises there, and multiplies receive timeouts by 1000: upstream
pydronecan #77 and #79). This is the small replacement: `send_frame` and `receive` over
any `can.BusABC`, sending on the caller's thread (no writer thread to lose errors in),
with the timeout in seconds as python-can takes it. Corral's own boards do not need it
(`companion.can.node` speaks to the bus directly); tools and peers built on
`dronecan.node.Node` do: `dronecan.node.Node(PythonCanDriver(bus, clock), node_id=...)`.
"""

from __future__ import annotations

import can
from dronecan.driver.common import AbstractDriver, CANFrame, DriverError

from companion.can.bus import send_timeout_s
from companion.clock import Clock, unix_time_us


class PythonCanDriver(AbstractDriver):
    def __init__(self, bus: can.BusABC, clock: Clock) -> None:
        super().__init__()
        self.bus = bus
        self.clock = clock

    def send_frame(self, frame: CANFrame) -> None:
        if frame.canfd:
            raise DriverError("CAN FD frames are not supported on this driver")
        msg = can.Message(arbitration_id=frame.id, data=bytes(frame.data),
                          is_extended_id=frame.extended)
        try:
            self.bus.send(msg, timeout=send_timeout_s(self.bus))
        except can.CanError as e:
            raise DriverError(f"send failed: {e}") from e
        self._tx_hook(self._frame(msg))

    def receive(self, timeout: float | None = None) -> CANFrame | None:
        """One frame, waiting up to `timeout` seconds (None: forever), or None."""
        try:
            msg = self.bus.recv(timeout)
        except can.CanError as e:
            raise DriverError(f"receive failed: {e}") from e
        if msg is None or msg.is_error_frame:
            return None
        frame = self._frame(msg)
        self._rx_hook(frame)
        return frame

    def _frame(self, msg: can.Message) -> CANFrame:
        return CANFrame(msg.arbitration_id, bytearray(msg.data), msg.is_extended_id,
                        ts_monotonic=self.clock.now_s(), ts_real=unix_time_us() / 1e6)

    def close(self) -> None:
        self.bus.shutdown()
