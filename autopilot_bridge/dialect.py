"""The one MAVLink dialect the bridge speaks.

`all` is common + ardupilotmega + development: the standard-modes messages
(AVAILABLE_MODES, CURRENT_MODE) still live in development.xml. COMPONENT_METADATA
and COMPONENT_INFORMATION, missing from pymavlink 2.4.50, are added to it
(`metadata_messages`), so every parser of this module decodes them, and so is Corral's
CORRAL_CHAIN_STATUS (`corral_messages`).
"""

from pymavlink.dialects.v20 import all as mavlink

from autopilot_bridge import corral_messages, metadata_messages

metadata_messages.register(mavlink)
corral_messages.register(mavlink)

__all__ = ["mavlink"]
