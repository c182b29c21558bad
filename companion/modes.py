"""Vehicle modes, numbered as ArduPilot Rover numbers the same modes.

Using Rover's numbers lets a GCS that knows that table show the right names, and
the standard-modes microservice maps each onto MAV_STANDARD_MODE where one fits.
"""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    MANUAL = 0
    HOLD = 4
    LOITER = 5
    DOCK = 8
    AUTO = 10
    RTL = 11
    GUIDED = 15

    @property
    def is_autonomous(self) -> bool:
        return self in (Mode.AUTO, Mode.RTL, Mode.GUIDED, Mode.LOITER, Mode.DOCK)
