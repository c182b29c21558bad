"""The chain formation on the wire: CORRAL_CHAIN_STATUS out and in, and the start command.

- What this boat says of its step (`chain_status_message`): streamed at 2 Hz by the
  telemetry streams, and sent at once whenever it changes (`ChainService.update`),
  broadcast, so the station and the neighbours follow the chain.
- Other boats' CORRAL_CHAIN_STATUS, heard on any link or on the router's local bus
  (vehicles of one process), go into the autopilot's `chain_peers`, as their
  GLOBAL_POSITION_INT goes into `partners`.
- COMMAND_LONG / COMMAND_INT MAV_CMD_CORRAL_WAIT_FORMATION_START (31100), param1 the
  formation id, broadcast (target system 0) or addressed to us, answered with one
  COMMAND_ACK:
  ACCEPTED: the boat was waiting on that formation in AUTO, armed, and goes on; or it
    already went on for an earlier copy of the same start (the station sends it both
    broadcast and addressed: the second copy is not an error);
  TEMPORARILY_REJECTED: the mission waits on that formation, but not now (still in
    transit, paused, disarmed, or stopped on a failed step): the station may retry;
  DENIED: the mission has no wait on that formation, or param1 is no id 0..255.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot_bridge.dialect import mavlink
from companion.autopilot import Autopilot
from companion.chain_steps import ChainState, PeerStatus, StartAnswer
from companion.modes import Mode
from mission import chain

M = mavlink
START_COMMAND = chain.WAIT_FORMATION_START
NO_ITEM = 0xFFFF
BROADCAST = 0
RESULTS = {StartAnswer.ACCEPTED: M.MAV_RESULT_ACCEPTED,
           StartAnswer.NOT_YET: M.MAV_RESULT_TEMPORARILY_REJECTED,
           StartAnswer.NOT_OURS: M.MAV_RESULT_DENIED}


def chain_fields(ap: Autopilot) -> tuple[int, int, int, int, int, int]:
    """(formation_id, seq, command, state, partner, progress) of this boat's step."""
    ex = ap.executor
    items = ex.items
    formation, last_chain = ex.chain_summary
    running_item = ex.has_items and ex.current < len(items)
    seq = ex.current if running_item else NO_ITEM
    command = items[ex.current].command if running_item else 0
    has_chain = last_chain >= 0
    partner = progress = 0
    if ex.failed is not None:
        state = ChainState.FAILED
        if ex.chain is not None:
            partner = ex.chain.report.partner
    elif not has_chain:
        state = ChainState.IDLE
    elif ex.finished:
        state = ChainState.DONE
    elif ap.mode is not Mode.AUTO or not ap.armed:
        state = ChainState.IDLE
    elif command in chain.CHAIN_COMMANDS:
        report = ex.chain.report_of(seq) if ex.chain is not None else None
        if report is None:  # not run yet: what it will say first
            state = ChainState.WAITING_START if command == START_COMMAND \
                else ChainState.DOCK_APPROACH if command in (chain.NAV_DOCK,
                                                             chain.NAV_CLOSE_RING) \
                else ChainState.SEPARATING if command == chain.NAV_SEPARATE \
                else ChainState.HOLDING_TARGET
        else:
            state, partner, progress = report.state, report.partner, report.progress
    elif ex.current <= last_chain:  # a chain item still to come
        state = ChainState.TRANSIT
    else:
        state = ChainState.DONE
    return formation & 0xFF, seq, command, int(state), partner & 0xFF, max(0, min(100, progress))


def chain_status_message(ap: Autopilot) -> object:
    return M.MAVLink_corral_chain_status_message(*chain_fields(ap))


class ChainService:
    def __init__(self, autopilot: Autopilot, system_id: int, component_id: int,
                 reply: Callable[[object], None], statustext: Callable[[int, str], None],
                 send_now: Callable[[], None]) -> None:
        """`send_now` sends CORRAL_CHAIN_STATUS at once (the streams' `send_now`)."""
        self.ap = autopilot
        self.system_id = system_id
        self.component_id = component_id
        self._reply = reply
        self._statustext = statustext
        self._send_now = send_now
        self._last: tuple[int, ...] | None = None

    def heard(self, msg: object) -> None:
        """Another boat's CORRAL_CHAIN_STATUS (from any link or the local bus)."""
        if msg.get_type() != "CORRAL_CHAIN_STATUS":  # type: ignore[attr-defined]
            return
        src = msg.get_srcSystem()  # type: ignore[attr-defined]
        if src == self.system_id:
            return
        m = msg
        self.ap.chain_peers.heard(PeerStatus(
            src, m.formation_id, m.seq, m.command, m.state, m.partner, m.progress,  # type: ignore[attr-defined]
            self.ap.clock.now_s()))

    def handle(self, msg: object, now_s: float) -> bool:
        """True when `msg` was the formation start (answered here, if ours)."""
        if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT") \
                or msg.command != START_COMMAND:  # type: ignore[attr-defined]
            return False
        if (msg.target_system not in (BROADCAST, self.system_id)  # type: ignore[attr-defined]
                or msg.target_component not in (BROADCAST, self.component_id)):  # type: ignore[attr-defined]
            return True
        formation = msg.param1  # type: ignore[attr-defined]
        if not math.isfinite(formation) or formation != int(formation) \
                or not 0 <= formation <= 255:
            result = M.MAV_RESULT_DENIED
            self._statustext(M.MAV_SEVERITY_WARNING,
                             f"Chain: start param1={formation:g}: a formation id 0..255")
        else:
            answer = self.ap.start_formation(int(formation))
            result = RESULTS[answer]
            if answer is not StartAnswer.ACCEPTED:
                self._statustext(M.MAV_SEVERITY_INFO if answer is StartAnswer.NOT_YET
                                 else M.MAV_SEVERITY_WARNING,
                                 f"Chain: formation {int(formation)} {answer.value}")
        self._reply(M.MAVLink_command_ack_message(
            START_COMMAND, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))  # type: ignore[attr-defined]
        return True

    def update(self, now_s: float) -> None:
        """CORRAL_CHAIN_STATUS at once when what it says has changed."""
        fields = chain_fields(self.ap)
        if fields != self._last:
            self._last = fields
            self._send_now()
