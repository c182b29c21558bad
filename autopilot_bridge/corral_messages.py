"""CORRAL_CHAIN_STATUS (31100), Corral's own message, added to the bridge's dialect.

The message is defined once, in `mission/dialect/corral.xml`, and pymavlink's generator
built its class into `mission.dialect.corral`. The bridge speaks pymavlink's `all`
dialect, which does not know it; this registers that generated class (and the
CORRAL_CHAIN_STATE enum) into `all`, as `metadata_messages` does for the two metadata
messages, so the router parses peers' reports and our frames carry the generator's
`crc_extra`, the one a pymavlink peer loading the Corral dialect checks.
"""

from __future__ import annotations

from typing import Any

from mission.dialect import corral

MESSAGE = corral.MAVLink_corral_chain_status_message
ENUM = "CORRAL_CHAIN_STATE"


def register(module: Any) -> None:
    """Add the message and its enum to a pymavlink dialect module, unless it has them."""
    if MESSAGE.id in module.mavlink_map:
        there = module.mavlink_map[MESSAGE.id].msgname
        if there != MESSAGE.msgname:
            raise RuntimeError(f"message id {MESSAGE.id} is {there} in {module.__name__}, "
                               f"not {MESSAGE.msgname}")
        return
    module.mavlink_map[MESSAGE.id] = MESSAGE
    setattr(module, f"MAVLINK_MSG_ID_{MESSAGE.msgname}", MESSAGE.id)
    setattr(module, MESSAGE.__name__, MESSAGE)
    module.enums[ENUM] = corral.enums[ENUM]
    for value, entry in corral.enums[ENUM].items():
        setattr(module, entry.name, value)
