"""The MAVLink command microservice: COMMAND_LONG and COMMAND_INT to autopilot calls.

Every command addressed to us, or broadcast (target system 0, as PX4 and ArduPilot
accept), gets exactly one COMMAND_ACK. Each handler names the parameters it reads; a
NaN where a value is required, or an infinity anywhere it reads, is refused (DENIED)
before anything is acted on. Unknown commands get UNSUPPORTED. A handler that raises
anyway (a bug) gets FAILED, a STATUSTEXT, a log entry and a count in
`handler_errors`: the GCS always hears back, and the boat carries on.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot_bridge.dialect import mavlink
from autopilot_bridge.modes import FROM_STANDARD_MODE, mode_from_base, mode_from_do_set_mode
from companion.autopilot import FORCE_MAGIC, Autopilot, Outcome
from companion.limits import SPEED_MAX_M_S
from companion.modes import Mode
from mission.items import SPEED_MIN_M_S

M = mavlink
log = logging.getLogger(__name__)
BROADCAST = 0


@dataclass(frozen=True)
class Command:
    """A command normalised from COMMAND_LONG or COMMAND_INT (lat/lon in degrees)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    is_int: bool
    source: tuple[int, int]

    def p(self, n: int) -> float:
        return self.params[n - 1]


class CommandRefused(Exception):
    def __init__(self, result: int, reason: str) -> None:
        super().__init__(reason)
        self.result = result
        self.reason = reason


def from_message(msg: object) -> Command:
    m = msg
    if m.get_type() == "COMMAND_INT":  # type: ignore[attr-defined]
        global_frame = m.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,  # type: ignore[attr-defined]
                                   M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                   M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                                   M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
        scale = 1e7 if global_frame else 1.0
        x, y = m.x / scale, m.y / scale  # type: ignore[attr-defined]
        params = (m.param1, m.param2, m.param3, m.param4, x, y, m.z)  # type: ignore[attr-defined]
        return Command(m.command, params, True, (m.get_srcSystem(), m.get_srcComponent()))  # type: ignore[attr-defined]
    params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)  # type: ignore[attr-defined]
    return Command(m.command, params, False, (m.get_srcSystem(), m.get_srcComponent()))  # type: ignore[attr-defined]


def require(cmd: Command, *numbers: int, nan_ok: tuple[int, ...] = ()) -> None:
    """Refuse the command if a parameter it reads is NaN (unless allowed) or infinite."""
    for n in numbers:
        v = cmd.p(n)
        if math.isinf(v) or (math.isnan(v) and n not in nan_ok):
            raise CommandRefused(M.MAV_RESULT_DENIED, f"param{n} is {v}")


def in_range(cmd: Command, n: int, lo: float, hi: float) -> float:
    v = cmd.p(n)
    if not lo <= v <= hi:
        raise CommandRefused(M.MAV_RESULT_DENIED, f"param{n}={v:g} outside {lo:g}..{hi:g}")
    return v


class CommandService:
    def __init__(self, autopilot: Autopilot, system_id: int, component_id: int,
                 accept_px4_modes: bool, send: Callable[[object], None],
                 statustext: Callable[[int, str], None],
                 set_interval: Callable[[int, float], bool],
                 request_message: Callable[[int, Command], Callable[[], None] | None]) -> None:
        self.ap = autopilot
        self.system_id = system_id
        self.component_id = component_id
        self.accept_px4_modes = accept_px4_modes
        self._send = send
        self._statustext = statustext
        self._set_interval = set_interval
        self._request_message = request_message
        self.handler_errors = 0
        """Commands whose handler raised: each still got one ACK (FAILED)."""
        self._after_ack: list[Callable[[], None]] = []
        self._handlers: dict[int, Callable[[Command], Outcome]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_DO_SET_MODE: self._do_set_mode,
            M.MAV_CMD_DO_SET_STANDARD_MODE: self._do_set_standard_mode,
            M.MAV_CMD_MISSION_START: self._mission_start,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._rtl,
            M.MAV_CMD_DO_REPOSITION: self._reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            M.MAV_CMD_DO_SET_HOME: self._set_home,
            M.MAV_CMD_DO_MOTOR_TEST: self._motor_test,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._request,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._capabilities,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            M.MAV_CMD_GET_HOME_POSITION: self._get_home,
            M.MAV_CMD_IMAGE_START_CAPTURE: self._image_capture,
        }

    def handle(self, msg: object, now_s: float) -> bool:
        if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT"):  # type: ignore[attr-defined]
            return False
        if (msg.target_system not in (BROADCAST, self.system_id)  # type: ignore[attr-defined]
                or msg.target_component not in (BROADCAST, self.component_id)):  # type: ignore[attr-defined]
            return True
        cmd = from_message(msg)
        self._after_ack = []
        result, severity, reason = self._execute(cmd)
        self._ack(cmd, result)
        if reason:
            self._statustext(severity, reason)
        if result == M.MAV_RESULT_ACCEPTED:
            for action in self._after_ack:  # e.g. the requested message: after its ACK
                try:
                    action()
                except Exception:
                    self._count_error(cmd)
        return True

    def _execute(self, cmd: Command) -> tuple[int, int, str]:
        """The MAV_RESULT for the command, and a STATUSTEXT (severity, text) if any."""
        handler = self._handlers.get(cmd.command)
        if handler is None:
            return M.MAV_RESULT_UNSUPPORTED, 0, ""
        try:
            outcome = handler(cmd)
            if outcome.accepted:
                return M.MAV_RESULT_ACCEPTED, 0, ""
            result = M.MAV_RESULT_FAILED if outcome.failed else M.MAV_RESULT_DENIED
            return result, M.MAV_SEVERITY_WARNING, outcome.reason
        except CommandRefused as e:
            return e.result, M.MAV_SEVERITY_WARNING, f"Command {cmd.command}: {e.reason}"
        except Exception as e:
            self._count_error(cmd)
            return (M.MAV_RESULT_FAILED, M.MAV_SEVERITY_ERROR,
                    f"Command {cmd.command} failed: {type(e).__name__}")

    def _count_error(self, cmd: Command) -> None:
        self.handler_errors += 1
        log.exception("command %d %s raised", cmd.command, cmd.params)

    def _ack(self, cmd: Command, result: int) -> None:
        self._send(M.MAVLink_command_ack_message(cmd.command, result, 0, 0, *cmd.source))

    # ----------------------------------------------------------- handlers
    def _arm_disarm(self, cmd: Command) -> Outcome:
        require(cmd, 1, 2, nan_ok=(2,))
        force = cmd.p(2) == FORCE_MAGIC
        if cmd.p(1) == 1:
            return self.ap.arm(force)
        if cmd.p(1) == 0:
            return self.ap.disarm(force)
        raise CommandRefused(M.MAV_RESULT_DENIED, f"param1={cmd.p(1):g}: 0 or 1")

    def _do_set_mode(self, cmd: Command) -> Outcome:
        require(cmd, 1, 2)
        base = int(cmd.p(1))
        if base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            sub = cmd.p(3)
            sub_mode = 0 if math.isnan(sub) or math.isinf(sub) else int(sub)
            mode = mode_from_do_set_mode(int(cmd.p(2)), sub_mode, self.accept_px4_modes)
        else:
            mode = mode_from_base(base)
        if mode is None:
            raise CommandRefused(M.MAV_RESULT_DENIED, f"no mode {int(cmd.p(2))}")
        return self.ap.set_mode(mode)

    def _do_set_standard_mode(self, cmd: Command) -> Outcome:
        require(cmd, 1)
        mode = FROM_STANDARD_MODE.get(int(cmd.p(1)))
        if mode is None:
            raise CommandRefused(M.MAV_RESULT_DENIED, f"no standard mode {int(cmd.p(1))}")
        return self.ap.set_mode(mode)

    def _mission_start(self, cmd: Command) -> Outcome:
        require(cmd, 1, 2, nan_ok=(1, 2))
        first = cmd.p(1)
        first_seq = None if math.isnan(first) or first <= 0 else int(first)
        return self.ap.start_mission(first_seq)

    def _rtl(self, cmd: Command) -> Outcome:
        return self.ap.set_mode(Mode.RTL)

    def _reposition(self, cmd: Command) -> Outcome:
        require(cmd, 1, 2, 5, 6, nan_ok=(1,))
        lat = in_range(cmd, 5, -90, 90)
        lon = in_range(cmd, 6, -180, 180)
        change_mode = int(cmd.p(2)) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if not change_mode and self.ap.mode is not Mode.GUIDED:
            raise CommandRefused(M.MAV_RESULT_DENIED, "not in GUIDED")
        speed = cmd.p(1)
        if not math.isnan(speed) and speed > 0:
            outcome = self.ap.set_speed(speed)
            if not outcome.accepted:
                return outcome
        return self.ap.go_to(lat, lon)

    def _change_speed(self, cmd: Command) -> Outcome:
        require(cmd, 2)
        speed = cmd.p(2)
        if speed in (-1.0, -2.0):  # -1 no change, -2 back to the default
            if speed == -2.0:
                self.ap.cruise_speed_m_s = self.ap.params.get("WP_SPEED")
            return Outcome(True)
        in_range(cmd, 2, SPEED_MIN_M_S, SPEED_MAX_M_S)
        return self.ap.set_speed(speed)

    def _set_home(self, cmd: Command) -> Outcome:
        require(cmd, 1)
        if cmd.p(1) == 1:
            return self.ap.set_home()
        if cmd.p(1) != 0:
            raise CommandRefused(M.MAV_RESULT_DENIED, f"param1={cmd.p(1):g}: 0 or 1")
        require(cmd, 5, 6)
        return self.ap.set_home(in_range(cmd, 5, -90, 90), in_range(cmd, 6, -180, 180))

    def _motor_test(self, cmd: Command) -> Outcome:
        require(cmd, 1, 2, 3, 4)
        motor = int(in_range(cmd, 1, 0, 2))
        throttle_type = int(cmd.p(2))
        if throttle_type == M.MOTOR_TEST_THROTTLE_PERCENT:
            demand = in_range(cmd, 3, -100, 100) / 100.0
        elif throttle_type == M.MOTOR_TEST_THROTTLE_PWM:
            demand = (in_range(cmd, 3, 1000, 2000) - 1500.0) / 500.0
        else:
            raise CommandRefused(M.MAV_RESULT_DENIED, f"throttle type {throttle_type}")
        return self.ap.motor_test(motor, demand, in_range(cmd, 4, 0.1, 600))

    def _message_interval(self, cmd: Command) -> Outcome:
        require(cmd, 1, 2)
        interval = cmd.p(2)
        if interval < -1:
            raise CommandRefused(M.MAV_RESULT_DENIED, f"interval {interval:g} us")
        if not self._set_interval(int(cmd.p(1)), interval):
            raise CommandRefused(M.MAV_RESULT_UNSUPPORTED, f"no message {int(cmd.p(1))}")
        return Outcome(True)

    def _provide(self, msg_id: int, cmd: Command) -> bool:
        sender = self._request_message(msg_id, cmd)
        if sender is None:
            return False
        self._after_ack.append(sender)
        return True

    def _request(self, cmd: Command) -> Outcome:
        require(cmd, 1)
        if not self._provide(int(cmd.p(1)), cmd):
            raise CommandRefused(M.MAV_RESULT_UNSUPPORTED, f"message {int(cmd.p(1))} n/a")
        return Outcome(True)

    def _capabilities(self, cmd: Command) -> Outcome:
        require(cmd, 1)
        self._provide(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, cmd)
        return Outcome(True)

    def _set_mission_current(self, cmd: Command) -> Outcome:
        require(cmd, 1)
        seq = int(cmd.p(1))
        if seq == -1:
            return Outcome(True)  # "no change" per the spec
        return self.ap.set_current_item(seq)

    def _get_home(self, cmd: Command) -> Outcome:
        if not self._provide(M.MAVLINK_MSG_ID_HOME_POSITION, cmd):
            return Outcome(False, "home not set", failed=True)
        return Outcome(True)

    def _image_capture(self, cmd: Command) -> Outcome:
        """One annotated JPEG of the camera's next frame, into the vision snapshot folder."""
        if self.ap.vision is None or self.ap.vision.snapshot_dir is None:
            raise CommandRefused(M.MAV_RESULT_UNSUPPORTED, "no camera snapshots here")
        self.ap.vision.request_snapshot()
        return Outcome(True)
