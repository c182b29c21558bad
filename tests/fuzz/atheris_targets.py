"""Coverage-guided fuzzing (atheris) of the frame parser, every vehicle handler and the loaders.

Not part of `make test` (the hypothesis slices in tests/unit are); run it for a long run:

    .venv/bin/pip install atheris
    .venv/bin/python -m tests.fuzz.atheris_targets frames   -atheris_runs=1000000
    .venv/bin/python -m tests.fuzz.atheris_targets vehicle  -atheris_runs=300000
    .venv/bin/python -m tests.fuzz.atheris_targets params   -atheris_runs=300000
    .venv/bin/python -m tests.fuzz.atheris_targets missions -atheris_runs=300000

Any exception that escapes, or a vehicle that answers a command with other than exactly
one COMMAND_ACK, stops the run with the input that did it. The seed inputs are the
corpus in tests/corpus/ (loaders) and a few well-formed frames (parser, vehicle).
"""

from __future__ import annotations

import sys
from pathlib import Path

import atheris

with atheris.instrument_imports(include=["autopilot_bridge", "companion", "mission", "params",
                                         "pymavlink"]):
    from autopilot_bridge.dialect import mavlink as M
    from autopilot_bridge.identity import COMPONENT_ID
    from autopilot_bridge.link import free_loopback_port, open_link
    from autopilot_bridge.router import Router
    from autopilot_bridge.vehicle import MavlinkVehicle
    from companion.autopilot import Autopilot
    from companion.clock import SimClock
    from mission.store import MissionStore, MissionStoreError, parse_mission_file
    from params import ParamError, ParamStore
    from params.catalog import all_params
    from params.registry import parse_param_file
    from sim.world import SimBoards, World
    from tests.unit.test_handler_fuzz import HANDLED

DEFS = all_params()
BY_NAME = {d.name: d for d in DEFS}
GCS = M.MAVLink(None, srcSystem=255, srcComponent=190)
# Messages a GCS sends (the same list the hypothesis slice draws from), and HEARTBEAT;
# the fuzzer picks one and fills its fields from the input.
GCS_MESSAGES = [*HANDLED, M.MAVLink_heartbeat_message, M.MAVLink_request_data_stream_message]


def fuzzed_message(fdp: atheris.FuzzedDataProvider) -> object:
    """A message of a GCS type, each field drawn from the input (NaN, inf, extremes)."""
    cls = GCS_MESSAGES[fdp.ConsumeIntInRange(0, len(GCS_MESSAGES) - 1)]
    msg = cls.__new__(cls)
    args = []
    for name, fmt in zip(cls.ordered_fieldnames, cls.fieldtypes, strict=True):
        length = cls.array_lengths[cls.ordered_fieldnames.index(name)] \
            if hasattr(cls, "array_lengths") else 0
        if fmt == "char":
            args.append(fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, max(length, 1))))
        elif fmt in ("float", "double"):
            args.append(fdp.ConsumeRegularFloat() if fdp.ConsumeBool()
                        else fdp.PickValueInList([float("nan"), float("inf"), -float("inf"),
                                                  0.0, 1e30, -1e30]))
        else:
            bits = {"uint8_t": 8, "int8_t": 8, "uint16_t": 16, "int16_t": 16,
                    "uint32_t": 32, "int32_t": 32, "uint64_t": 64, "int64_t": 64}[fmt]
            signed = not fmt.startswith("u")
            value = fdp.ConsumeIntInRange(-(1 << (bits - 1)) if signed else 0,
                                          (1 << (bits - 1)) - 1 if signed else (1 << bits) - 1)
            if length:
                args.append([value] * length)
            else:
                args.append(value)
    msg.__init__(*args)
    return msg


class VehicleUnderFuzz:
    def __init__(self) -> None:
        self.world = World(seed=0)
        self.clock = SimClock()
        self.router = Router([open_link(f"udpout:127.0.0.1:{free_loopback_port()}")],
                             self.clock)
        params = ParamStore(DEFS)
        ap = Autopilot(params, SimBoards(self.world.add_boat(0.0, 0.0, 0.0)),
                       self.world.clock, MissionStore())
        self.vehicle = MavlinkVehicle(ap, self.router, self.clock)
        self.sent: list[object] = []
        self.parser = M.MAVLink(None)
        original = self.router.send

        def record(frame: bytes, link: int | None = None) -> None:
            # What leaves the vehicle, read back as a GCS would read it.
            self.sent.extend(self.parser.parse_buffer(frame) or [])
            original(frame, link)

        self.router.send = record  # type: ignore[method-assign]

    def one(self, data: bytes) -> None:
        fdp = atheris.FuzzedDataProvider(data)
        for _ in range(fdp.ConsumeIntInRange(1, 6)):
            try:
                msg = fuzzed_message(fdp)
                frame = msg.pack(GCS)  # type: ignore[attr-defined]
            except Exception:
                continue  # a field the wire format cannot carry: not an input a GCS can send
            is_command = msg.get_type() in ("COMMAND_LONG", "COMMAND_INT")  # type: ignore[attr-defined]
            self.sent.clear()
            self.router.feed(0, ("127.0.0.1", 14550), frame)
            self.clock.advance(fdp.ConsumeIntInRange(0, 2000) / 1000.0)
            self.vehicle.update()
            acks = [m for m in self.sent if m.get_type() == "COMMAND_ACK"]  # type: ignore[attr-defined]
            addressed = (getattr(msg, "target_system", 0) in (0, self.vehicle.system_id)
                         and getattr(msg, "target_component", 0) in (0, COMPONENT_ID))
            if is_command and addressed and len(acks) != 1:
                raise AssertionError(f"{len(acks)} COMMAND_ACKs for {msg}")
        self.world.step()
        self.vehicle.ap.step()


def frames(data: bytes) -> None:
    ROUTER.feed(0, ("127.0.0.1", 1), data)


def params(data: bytes) -> None:
    try:
        parse_param_file(Path("fuzz.parm"), data, BY_NAME)
    except ParamError:
        pass


def missions(data: bytes) -> None:
    try:
        parse_mission_file(Path("fuzz.json"), data)
    except MissionStoreError:
        pass


if __name__ == "__main__":
    target = sys.argv.pop(1) if len(sys.argv) > 1 else "frames"
    if target == "frames":
        ROUTER = Router([open_link(f"udpout:127.0.0.1:{free_loopback_port()}")], SimClock())
        ROUTER.subscribe(lambda msg, link: None)
        fn = frames
    elif target == "vehicle":
        under = VehicleUnderFuzz()
        fn = under.one
    elif target == "params":
        fn = params
    elif target == "missions":
        fn = missions
    else:
        raise SystemExit(f"unknown target {target!r}: frames, vehicle, params or missions")
    atheris.Setup(sys.argv, fn)
    atheris.Fuzz()
