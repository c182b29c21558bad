"""The dock command: MAV_CMD_USER_1 (31010), a long-running command per the protocol.

param1 is the partner's system id, param2 the timeout in seconds (0: `DOCK_TIMEOUT`).
Accepted, it is answered COMMAND_ACK MAV_RESULT_IN_PROGRESS with `progress` (0–100 as
approach, acquire, servo, contact; `docking.dock_mode`) whenever that changes and at
least every `PROGRESS_EVERY_S`, then once with the final result: ACCEPTED on contact,
FAILED with the reason in a STATUSTEXT (timeout, target lost, another mode), or
CANCELLED after COMMAND_CANCEL. A NaN, a fraction, our own id, an id outside 1..255 or
a system never heard is DENIED before anything moves.

COMMAND_CANCEL (message 80) is in MAVLink's development.xml, which pymavlink's dialects
do not include yet, so the router cannot parse it today; until the dialect carries it,
the same cancel is asked with the dock command itself, param1 = 0 ("dock with no one"),
and answered by the running dock's final ACK, CANCELLED (nothing running: DENIED).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot_bridge.dialect import mavlink
from companion.autopilot import Autopilot

M = mavlink
DOCK_COMMAND = M.MAV_CMD_USER_1
PROGRESS_EVERY_S = 1.0
BROADCAST = 0
# MAV_RESULT_CANCELLED is 6 in MAVLink's common.xml; the pymavlink we pin predates it
# (its MAV_RESULT jumps from IN_PROGRESS 5 to COMMAND_LONG_ONLY 7): its name when it has it.
MAV_RESULT_CANCELLED = getattr(M, "MAV_RESULT_CANCELLED", 6)
CANCEL_PARAM1 = 0  # the dock command with no partner: cancel (see above)


@dataclass
class _Running:
    source: tuple[int, int]
    progress: int = -1
    sent_s: float = -math.inf
    cancelled: bool = False


class DockCommand:
    def __init__(self, autopilot: Autopilot, system_id: int, component_id: int,
                 reply: Callable[[object], None],
                 statustext: Callable[[int, str], None]) -> None:
        self.ap = autopilot
        self.system_id = system_id
        self.component_id = component_id
        self._reply = reply
        self._statustext = statustext
        self._running: _Running | None = None

    def handle(self, msg: object, now_s: float) -> bool:
        """True when `msg` was the dock command or its cancel (answered here)."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "COMMAND_CANCEL":
            if msg.command != DOCK_COMMAND:  # type: ignore[attr-defined]
                return False
            if self._addressed(msg):
                self._cancel(msg)
            return True
        if kind not in ("COMMAND_LONG", "COMMAND_INT") or msg.command != DOCK_COMMAND:  # type: ignore[attr-defined]
            return False
        if not self._addressed(msg):
            return True
        source = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        if msg.param1 == CANCEL_PARAM1 and self._running is not None:  # type: ignore[attr-defined]
            self._cancel(msg)
            return True
        reason = self._refusal(msg.param1, msg.param2)  # type: ignore[attr-defined]
        if reason is None:
            timeout_s = msg.param2 or self.ap.params.get("DOCK_TIMEOUT")  # type: ignore[attr-defined]
            outcome = self.ap.dock(int(msg.param1), float(timeout_s))  # type: ignore[attr-defined]
            if outcome.accepted:
                if self._running is not None:  # the dock it replaces ends here, said so
                    self._ack(self._running.source, M.MAV_RESULT_FAILED)
                self._running = _Running(source)
                self.update(now_s)
                return True
            result = M.MAV_RESULT_FAILED if outcome.failed else M.MAV_RESULT_DENIED
            reason = outcome.reason
        else:
            result = M.MAV_RESULT_DENIED
        self._ack(source, result)
        self._statustext(M.MAV_SEVERITY_WARNING, reason)
        return True

    def _refusal(self, partner: float, timeout_s: float) -> str | None:
        if not math.isfinite(partner) or partner != int(partner) or not 1 <= partner <= 255:
            return f"Dock: param1={partner:g}: a system id 1..255"
        if int(partner) == self.system_id:
            return "Dock: param1 is our own system id"
        if not math.isfinite(timeout_s) or timeout_s < 0:
            return f"Dock: param2={timeout_s:g}: a timeout >= 0 s"
        return None

    def update(self, now_s: float) -> None:
        """Progress while the dock runs, and its final result once it ends."""
        run = self._running
        dock = self.ap.dock_loop
        if run is None or dock is None:
            return
        if dock.end is not None:
            self._running = None
            if run.cancelled:
                result = MAV_RESULT_CANCELLED
            elif dock.end.success:
                result = M.MAV_RESULT_ACCEPTED
            else:
                result = M.MAV_RESULT_FAILED
            self._ack(run.source, result, 100 if dock.end.success else 0)
            return
        if dock.progress != run.progress or now_s - run.sent_s >= PROGRESS_EVERY_S:
            run.progress, run.sent_s = dock.progress, now_s
            self._ack(run.source, M.MAV_RESULT_IN_PROGRESS, dock.progress)

    def _cancel(self, msg: object) -> None:
        run = self._running
        if run is None:
            return  # nothing running: the protocol says nothing is sent
        run.cancelled = self.ap.cancel_dock()
        self.update(math.inf)

    def _addressed(self, msg: object) -> bool:
        return (msg.target_system in (BROADCAST, self.system_id)  # type: ignore[attr-defined]
                and msg.target_component in (BROADCAST, self.component_id))  # type: ignore[attr-defined]

    def _ack(self, source: tuple[int, int], result: int, progress: int = 0) -> None:
        self._reply(M.MAVLink_command_ack_message(DOCK_COMMAND, result, progress, 0, *source))
