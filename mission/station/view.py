"""The station's live display (`rich`): one row per boat, and the timeline's last events.
Built from `Station.snapshot()` and `Station.events` only, as the web page will be."""

from __future__ import annotations

from autopilot_bridge.dialect import mavlink as M
from mission.station.fleet import Event

EVENTS_SHOWN = 12


def table(snapshot: dict):  # type: ignore[no-untyped-def]
    from rich.table import Table

    t = Table(title=f"Corral station  t = {snapshot['t_s']:.0f} s", expand=False)
    for col in ("boat", "position", "hdg", "mode", "batt", "link", "step", "chain"):
        t.add_column(col)
    for b in snapshot["boats"]:
        pos = "-" if b["lat_deg"] is None else f"{b['lat_deg']:.6f}, {b['lon_deg']:.6f}"
        hdg = "-" if b["heading_deg"] is None else f"{b['heading_deg']:.0f}°"
        batt = "-" if b["battery_pct"] is None else f"{b['battery_pct']} %"
        link = "LOST" if b["lost"] else f"{100 * b['link_quality']:.0f} %"
        chain = "-"
        if b["chain"] is not None:
            c = b["chain"]
            chain = c["state_name"] + (f" ↔ {c['partner']}" if c["partner"] else "") + \
                (f" {c['progress']} %" if c["progress"] else "")
        mode = b["mode"] + (" armed" if b["armed"] else "")
        t.add_row(str(b["system_id"]), pos, hdg, mode, batt, link, b.get("step", "-"), chain,
                  style="red" if b["lost"] else None)
    f = snapshot.get("formation")
    if f is not None:
        state = ("RING CLOSED" if f["ring_closed_s"] is not None else
                 f"STOPPED: {f['failure']}" if f["failure"] else
                 "forming" if f["started_s"] is not None else "not started")
        t.caption = (f"formation: {state}; dockings {f['dockings']['succeeded']}/"
                     f"{f['dockings']['tried']} succeeded/tried")
    return t


def event_line(ev: Event) -> str:
    mark = "!" if ev.severity <= M.MAV_SEVERITY_WARNING else " "
    return f"[{ev.t_s:7.1f} s]{mark} {ev.text}"


def screen(snapshot: dict, events: list[Event]):  # type: ignore[no-untyped-def]
    from rich.console import Group
    from rich.text import Text

    lines = [event_line(e) for e in events[-EVENTS_SHOWN:]]
    return Group(table(snapshot), Text("\n".join(lines)))
