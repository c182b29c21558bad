"""The other nodes on the bus: who is there, how they say they are, and what they are.

Callbacks in, no loop (after pydronecan's `app/node_monitor.py`): NodeStatus marks a node
seen; a node silent for `OFFLINE_AFTER_S` is offline; a node seen for the first time (or
again after a restart, its uptime going back) is asked its name with GetNodeInfo.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import dronecan
from dronecan import transport

from companion.can.node import HEALTH_OK, CanNode

OFFLINE_AFTER_S = 3.0
INFO_RETRY_S = 5.0  # a node that did not answer GetNodeInfo is asked again this much later


@dataclass
class NodeEntry:
    node_id: int
    last_seen_s: float
    uptime_s: int
    health: int
    mode: int
    name: str | None = None
    """From GetNodeInfo: e.g. "org.corral.sim.gnss"; None until it answered."""
    _info_asked_s: float | None = None
    _offline_reported: bool = False

    def online(self, now_s: float) -> bool:
        return now_s - self.last_seen_s <= OFFLINE_AFTER_S

    @property
    def healthy(self) -> bool:
        return self.health == HEALTH_OK


class NodeMonitor:
    def __init__(self, node: CanNode,
                 on_change: Callable[[NodeEntry, str], None] | None = None) -> None:
        """`on_change(entry, what)` with what in "online", "offline", "restarted", "named"."""
        self.node = node
        self.nodes: dict[int, NodeEntry] = {}
        self.on_change = on_change
        node.subscribe(dronecan.uavcan.protocol.NodeStatus, self._on_status)

    def _on_status(self, t: transport.Transfer) -> None:
        now = self.node.clock.now_s()
        status = t.payload
        entry = self.nodes.get(t.source_node_id)
        if entry is None:
            entry = self.nodes[t.source_node_id] = NodeEntry(
                t.source_node_id, now, status.uptime_sec, status.health, status.mode)
            self._say(entry, "online")
        else:
            was_online = entry.online(now)
            entry._offline_reported = False
            restarted = status.uptime_sec < entry.uptime_s
            entry.last_seen_s, entry.uptime_s = now, status.uptime_sec
            entry.health, entry.mode = status.health, status.mode
            if restarted:
                entry.name, entry._info_asked_s = None, None
                self._say(entry, "restarted")
            elif not was_online:
                self._say(entry, "online")
        if entry.name is None and (entry._info_asked_s is None
                                   or now - entry._info_asked_s >= INFO_RETRY_S):
            self._ask_info(entry, now)

    def _ask_info(self, entry: NodeEntry, now_s: float) -> None:
        entry._info_asked_s = now_s

        def on_info(response: object | None) -> None:
            if response is not None:
                # a name not in UTF-8 is a broken board to name, not a reason to raise
                entry.name = bytes(response.name).decode(  # type: ignore[attr-defined]
                    "utf-8", errors="replace")
                self._say(entry, "named")

        self.node.request(dronecan.uavcan.protocol.GetNodeInfo.Request(), entry.node_id,
                          on_info)

    def check(self) -> None:
        """Report nodes that went silent; the owner calls this from its loop."""
        now = self.node.clock.now_s()
        for entry in self.nodes.values():
            if not entry.online(now) and not entry._offline_reported:
                entry._offline_reported = True
                entry.name, entry._info_asked_s = None, None  # ask afresh when it returns
                self._say(entry, "offline")

    def online(self, node_id: int) -> bool:
        entry = self.nodes.get(node_id)
        return entry is not None and entry.online(self.node.clock.now_s())

    def _say(self, entry: NodeEntry, what: str) -> None:
        if self.on_change is not None:
            self.on_change(entry, what)
