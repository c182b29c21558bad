"""Where the other boats are: each system's last GLOBAL_POSITION_INT, with its age.

The dock's loop B steers towards the partner's own report of its position, heard over
MAVLink as a GCS would hear it (on one SITL process through the router's local bus,
on the water over the shared radio). No I/O: the bridge calls `heard`, the autopilot
asks `position`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PartnerFix:
    system_id: int
    lat_deg: float
    lon_deg: float
    heard_s: float
    """When we heard it (the autopilot's clock)."""
    heading_deg: float | None = None
    """Its own heading (true north), or None when it did not say (hdg UINT16_MAX)."""

    def age_s(self, now_s: float) -> float:
        return now_s - self.heard_s


class Partners:
    MAX_SYSTEMS = 255  # MAVLink system ids are 1..255: the table is bounded by the protocol

    def __init__(self) -> None:
        self._fixes: dict[int, PartnerFix] = {}

    def heard(self, system_id: int, lat_deg: float, lon_deg: float, now_s: float,
              heading_deg: float | None = None) -> None:
        if not 1 <= system_id <= self.MAX_SYSTEMS:
            return
        if not (-90.0 < lat_deg < 90.0 and -180.0 <= lon_deg <= 180.0):
            return  # a position nobody can steer to (INT32_MAX: "unknown"; a pole has no
            # local frame to steer in)
        if heading_deg is not None:
            # 0..360 inclusive (36000 cdeg is north too); UINT16_MAX cdeg is "unknown"
            heading_deg = heading_deg % 360.0 if 0.0 <= heading_deg <= 360.0 else None
        self._fixes[system_id] = PartnerFix(system_id, lat_deg, lon_deg, now_s, heading_deg)

    def position(self, system_id: int) -> PartnerFix | None:
        return self._fixes.get(system_id)

    def known(self) -> list[int]:
        return sorted(self._fixes)
