"""What an outer loop hands the inner loop, and the one protocol every outer loop keeps.

The paper's Fig. 7: exactly one outer loop is active at a time (GPS guidance, station
keeping, later the visual servo and the learner); it turns the navigation state into
a setpoint, and the always-active inner loop turns that into thrust.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from companion.navigation import BodyState


@dataclass(frozen=True)
class HeadingSpeed:
    """Steer to a heading at a signed surge speed; the inner loop closes both."""

    heading_rad: float
    """ψ_d, clockwise from north."""
    surge_m_s: float
    """u_d over ground along the bow; negative asks to go astern."""


@dataclass(frozen=True)
class SurgeYaw:
    """Normalised demands straight to the mixer (manual sticks, a stop)."""

    surge: float
    """-1..1, positive ahead."""
    yaw: float
    """-1..1, positive turns clockwise (to starboard)."""


Setpoint = HeadingSpeed | SurgeYaw

STOP = SurgeYaw(0.0, 0.0)


class OuterLoop(Protocol):
    def update(self, nav: BodyState) -> Setpoint:
        """The setpoint for the navigation state `nav` (stamped with its time)."""
        ...
