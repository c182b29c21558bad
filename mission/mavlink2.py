"""A pymavlink connection that speaks MAVLink 2 with the bridge's dialect from its first frame.

`mavutil.mavlink_connection` starts on its MAVLink 1 module and moves to MAVLink 2 only
if the first frame it hears is MAVLink 2, by setting `MAVLINK20` in the environment of
the whole process. A ground side whose first frame is MAVLink 1 (an old radio, a
mavutil peer) would then stay on MAVLink 1 for good: no STATUSTEXT `id`/`chunk_seq`,
no CORRAL_CHAIN_STATUS (id 31100 does not fit in a MAVLink 1 frame), and its `*_send`
helpers would encode MAVLink 1, which cannot carry Corral's ids. So the connection's
parser and encoder are replaced by the bridge's dialect (`autopilot_bridge.dialect`,
MAVLink 2, the one the boats speak) and pymavlink is told the protocol is settled. A
MAVLink 2 parser still reads MAVLink 1 frames; what is sent is MAVLink 2.
"""

from __future__ import annotations

from pymavlink import mavutil

from autopilot_bridge.dialect import mavlink as M


def open_mavlink2(url: str, source_system: int, source_component: int) -> mavutil.mavfile:
    """`mavutil.mavlink_connection(url)` on the bridge's MAVLink 2 dialect.

    No `dialect=` is passed: pymavlink's `set_dialect` would swap mavutil's module-wide
    dialect for everyone in the process, and this connection does not use it.
    """
    conn = mavutil.mavlink_connection(url, source_system=source_system,
                                      source_component=source_component)
    use_mavlink2(conn)
    return conn


def use_mavlink2(conn: mavutil.mavfile) -> None:
    """Give an open connection the bridge dialect's parser and encoder, before any frame.

    Keeps the ids it sends as and its robust parsing; `first_byte = False` stops mavutil's
    `auto_mavlink_version`, the code that would set `MAVLINK20` and swap the parser.
    """
    conn.mav = M.MAVLink(conn, srcSystem=conn.source_system,
                         srcComponent=conn.source_component)
    conn.mav.robust_parsing = conn.robust_parsing
    conn.first_byte = False
    conn.WIRE_PROTOCOL_VERSION = M.WIRE_PROTOCOL_VERSION
