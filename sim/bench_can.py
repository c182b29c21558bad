"""`corral bench --can`: what the CAN path costs.

* the frames per second the companion's CAN driver decodes: a virtual bus loaded with a
  recording of the simulated boards' own traffic (IMU, GNSS, compass, battery, ESC status,
  NodeStatus), drained by `CanBoards.read()`;
* the frames per second it encodes and sends (esc.RawCommand, one frame each);
* the SITL real-time factor, one boat at speedup 0, through the CAN path beside the
  in-process boards.
"""

from __future__ import annotations

import can
import numpy as np

from companion.can.boards import CanBoards, CanBoardsConfig
from companion.can.bus import BusSpec, open_bus
from companion.clock import SimClock, perf_s
from sim.can_nodes import SimCanBoards, SimCanPlant
from sim.world import World


def recorded_traffic(sim_s: float) -> list[can.Message]:
    """The frames the simulated boards send in `sim_s` seconds of a boat at rest."""
    world = World(seed=1)
    boat = world.add_boat(0.0, 0.0, 0.0)
    bus = can.Bus(interface="virtual", channel="corral-bench-record")
    tap = can.Bus(interface="virtual", channel="corral-bench-record")
    plant = SimCanPlant(world, [SimCanBoards(boat, bus, world.clock, np.random.default_rng(1))])
    frames = []
    for _ in range(round(sim_s / world.spec.dt_s)):
        plant.step()
        while (msg := tap.recv(0.0)) is not None:
            frames.append(msg)
    bus.shutdown()
    tap.shutdown()
    return frames


def decode_frames_per_s(frames: list[can.Message]) -> float:
    channel = "corral-bench-decode"
    sender = can.Bus(interface="virtual", channel=channel)
    boards = CanBoards(lambda: open_bus(BusSpec("virtual", channel)), SimClock(),
                       CanBoardsConfig(esc_rate_hz=5.0))
    for msg in frames:
        sender.send(msg)
    start = perf_s()
    while boards.node.poll():
        pass
    elapsed = perf_s() - start
    if boards.node.counters.frames_rx != len(frames):
        raise RuntimeError(f"{len(frames) - boards.node.counters.frames_rx} frames lost")
    sender.shutdown()
    if boards.node.bus is not None:
        boards.node.bus.shutdown()
    return len(frames) / elapsed


def encode_frames_per_s(count: int = 5000) -> float:
    channel = "corral-bench-encode"
    sink = can.Bus(interface="virtual", channel=channel)
    boards = CanBoards(lambda: open_bus(BusSpec("virtual", channel)), SimClock())
    start = perf_s()
    for i in range(count):
        boards.command_thrusters((i % 200) / 100.0 - 1.0, 0.5)
    elapsed = perf_s() - start
    sink.shutdown()
    if boards.node.bus is not None:
        boards.node.bus.shutdown()
    return count / elapsed


def run(sim_s: float) -> None:
    from sim.bench import sim_real_time_factor

    frames = recorded_traffic(10.0)
    rx = decode_frames_per_s(frames)
    tx = encode_frames_per_s()
    per_sim_s = len(frames) / 10.0
    in_process = sim_real_time_factor(1, sim_s)
    through_can = sim_real_time_factor(1, sim_s, can_bus=True)
    print("| row | value |")
    print("|---|---|")
    print(f"| CAN frames/s decoded by the driver (the sim boards' own mix) | {rx:,.0f} |")
    print(f"| CAN frames/s encoded and sent (esc.RawCommand) | {tx:,.0f} |")
    print(f"| CAN frames per simulated second, one boat | {per_sim_s:,.0f} |")
    print(f"| sim real-time factor, 1 boat, in-process boards | {in_process:.1f}× |")
    print(f"| sim real-time factor, 1 boat, boards over CAN (virtual bus) | {through_can:.1f}× |")
