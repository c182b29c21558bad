"""The one MAVLink dialect the bridge speaks.

`all` is common + ardupilotmega + development: the standard-modes messages
(AVAILABLE_MODES, CURRENT_MODE) still live in development.xml.
"""

from pymavlink.dialects.v20 import all as mavlink

__all__ = ["mavlink"]
