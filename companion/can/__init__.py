"""The boards over CAN: DroneCAN (UAVCAN v0) standard messages on any python-can bus.

`bus` opens a python-can bus by backend name; `transfers` turns DroneCAN payloads into
CAN frames and frames back into transfers (no I/O); `node` is a DroneCAN node on a bus,
stepped by its owner's loop and clock; `node_monitor` tracks the other nodes;
`boards` implements the companion's `Boards` seam over them; `driver` adapts a python-can
bus to the dronecan package's own node API (what a peer built with that package uses).
"""
