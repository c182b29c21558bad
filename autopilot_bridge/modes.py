"""How modes appear on the wire: heartbeat flags, standard modes, and PX4's layout.

Our custom_mode is the Rover-numbered `Mode`. The standard-modes microservice
(AVAILABLE_MODES, CURRENT_MODE, DO_SET_STANDARD_MODE) lets a generic GCS discover
and name them. MAVSDK, talking to a generic autopilot, encodes modes with PX4's
layout (main mode in bits 16..23, sub mode in 24..31); those are translated too,
so `MissionRaw.start_mission` and `Action.hold` work under either identity.
"""

from __future__ import annotations

from autopilot_bridge.dialect import mavlink
from companion.modes import Mode

# Only where the spec's definition fits a boat. POSITION_HOLD is a *manual* mode that
# the spec reserves for multicopters ("other vehicle types must not support this
# mode"), so LOITER, an automatic station keeping, is a non-standard mode.
STANDARD_MODE: dict[Mode, int] = {
    Mode.MANUAL: mavlink.MAV_STANDARD_MODE_NON_STANDARD,
    Mode.HOLD: mavlink.MAV_STANDARD_MODE_NON_STANDARD,
    Mode.LOITER: mavlink.MAV_STANDARD_MODE_NON_STANDARD,
    Mode.AUTO: mavlink.MAV_STANDARD_MODE_MISSION,
    Mode.RTL: mavlink.MAV_STANDARD_MODE_SAFE_RECOVERY,
    Mode.GUIDED: mavlink.MAV_STANDARD_MODE_NON_STANDARD,
    Mode.DOCK: mavlink.MAV_STANDARD_MODE_NON_STANDARD,  # Rover's DOCK number, our partner
}
FROM_STANDARD_MODE: dict[int, Mode] = {
    std: mode for mode, std in STANDARD_MODE.items()
    if std != mavlink.MAV_STANDARD_MODE_NON_STANDARD
}
# AVAILABLE_MODES.mode_name: the case ArduPilot Rover and QGroundControl show.
MODE_NAMES: dict[Mode, str] = {
    Mode.MANUAL: "Manual", Mode.HOLD: "Hold", Mode.LOITER: "Loiter",
    Mode.AUTO: "Auto", Mode.RTL: "RTL", Mode.GUIDED: "Guided", Mode.DOCK: "Dock",
}

# PX4 custom-mode layout: (main, sub) → our mode.
_PX4_MAIN_MANUAL, _PX4_MAIN_POSCTL, _PX4_MAIN_AUTO, _PX4_MAIN_OFFBOARD = 1, 3, 4, 6
_PX4_SUB_LOITER, _PX4_SUB_MISSION, _PX4_SUB_RTL = 3, 4, 5
_FROM_PX4: dict[tuple[int, int], Mode] = {
    (_PX4_MAIN_MANUAL, 0): Mode.MANUAL,
    (_PX4_MAIN_POSCTL, 0): Mode.LOITER,
    (_PX4_MAIN_AUTO, _PX4_SUB_LOITER): Mode.LOITER,
    (_PX4_MAIN_AUTO, _PX4_SUB_MISSION): Mode.AUTO,
    (_PX4_MAIN_AUTO, _PX4_SUB_RTL): Mode.RTL,
    (_PX4_MAIN_OFFBOARD, 0): Mode.GUIDED,
}


def mode_from_custom(custom_mode: int, accept_px4_layout: bool) -> Mode | None:
    """Our mode for a SET_MODE custom_mode: a Rover number, or PX4's packed layout."""
    try:
        return Mode(custom_mode)
    except ValueError:
        pass
    if accept_px4_layout and custom_mode >= 1 << 16:
        return mode_from_px4((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
    return None


def mode_from_do_set_mode(custom_mode: int, sub_mode: int, accept_px4_layout: bool) -> Mode | None:
    """Our mode for DO_SET_MODE's param2 (custom mode) and param3 (custom sub-mode).

    A sub-mode only exists in PX4's layout, where main mode 4 (AUTO) collides with
    Rover's HOLD: a non-zero sub-mode therefore means PX4, as MAVSDK sends it.
    """
    if accept_px4_layout and sub_mode > 0:
        return mode_from_px4(custom_mode, sub_mode)
    try:
        return Mode(custom_mode)
    except ValueError:
        pass
    return mode_from_px4(custom_mode, 0) if accept_px4_layout else None


def mode_from_px4(main_mode: int, sub_mode: int) -> Mode | None:
    return _FROM_PX4.get((main_mode, sub_mode)) or _FROM_PX4.get((main_mode, 0))


def mode_from_base(base_mode: int) -> Mode | None:
    """Our mode for a DO_SET_MODE without the custom-mode flag (MAV_MODE values)."""
    if base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED:
        return Mode.AUTO
    if base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED:
        return Mode.GUIDED
    if base_mode & mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED:
        return Mode.MANUAL
    return None


def base_mode_flags(mode: Mode, armed: bool) -> int:
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if mode is Mode.MANUAL:
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    else:
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode in (Mode.AUTO, Mode.RTL):
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    if mode in (Mode.AUTO, Mode.RTL, Mode.GUIDED, Mode.LOITER, Mode.DOCK):
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    return flags


def available_modes() -> list[mavlink.MAVLink_available_modes_message]:
    modes = list(Mode)
    return [
        mavlink.MAVLink_available_modes_message(
            len(modes), i + 1, STANDARD_MODE[m], int(m), 0, MODE_NAMES[m].encode())
        for i, m in enumerate(modes)
    ]
