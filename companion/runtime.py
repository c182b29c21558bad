"""The one runtime: boats on a control clock, the links through the router, slow work aside.

`corral run` drives it on the wall clock with the configured boards; SITL drives the same
`Runner` in lock-step, letting a `Plant` (the simulated world) advance the control clock
by one tick before the boats run. Either way one loop does, in order, every tick:

1. the plant, if any, advances the world and the control clock by `tick_s`;
2. every boat runs the loops the rate table says are due (a boat whose step raises is put
   into HOLD with its thrusters stopped and a STATUSTEXT; the other boats fly on);
3. the router serves the links until the next tick is due on the wall clock
   (`speedup` × real time; at 0, as fast as possible, looking at idle links every
   `IDLE_POLL_S` of wall time, with a small burst budget so a bulk transfer runs at link
   speed).

Link-level timing (stream rates, retries) runs on the wall clock, control on the control
clock: a fast simulation never confuses a real GCS.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from autopilot_bridge.camera_component import CameraComponent
from autopilot_bridge.dialect import mavlink
from autopilot_bridge.identity import Identity
from autopilot_bridge.router import Router
from autopilot_bridge.signing import SigningConfig
from autopilot_bridge.vehicle import MavlinkVehicle
from companion.autopilot import Autopilot, Severity
from companion.boards import Boards
from companion.clock import Clock, WallClock
from companion.docking.sarsa_servo import Q_FILE
from companion.loop_timing import LoopTiming
from companion.modes import Mode
from companion.video_stream import (
    StreamBind,
    VideoStreamServer,
    dock_loop_name,
    pipeline_view,
    snapshot_lookup,
)
from companion.worker import LockstepWorker, Stamped, ThreadWorker, Worker
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params

log = logging.getLogger(__name__)

TICK_S = 0.01  # the fastest loop in the rate table (sensor read, 100 Hz)
BURST_BUDGET_S = 0.005  # at speedup 0, how long I/O may hold the world during a transfer
IDLE_POLL_S = 0.0005  # at speedup 0, how often idle links are looked at (wall time)
FAR_BEHIND_S = 0.5  # a slow machine: start pacing afresh rather than burst to catch up
# SITL's stand-in for the detector's time on a boat: the paper's FAST+SIFT+PROSAC took about
# 1 s a frame on a Core 2 Duo; a current companion computer, a few hundred milliseconds.
SLOW_WORK_LATENCY_S = 0.3


class Plant(Protocol):
    """What advances the world (and the control clock) by one tick: the simulator."""

    def step(self) -> None: ...


@dataclass
class Boat:
    """One boat's stack: the autopilot on its boards and the MAVLink vehicle around it."""

    autopilot: Autopilot
    vehicle: MavlinkVehicle
    state_dir: Path | None
    faults: int = 0
    """Control steps that raised (the boat was put into HOLD)."""
    link_faults: int = 0
    """Vehicle updates (telemetry, retries) that raised; the boat flew on."""
    _faulted: bool = field(default=False, repr=False)


def build_boat(boards: Boards, clock: Clock, router: Router, link_clock: Clock,
               state_dir: Path | None, system_id: int | None = None,
               signing_key: Path | None = None) -> Boat:
    """Parameters and missions from `state_dir` (None: in memory), autopilot, vehicle.

    `system_id` is the MAVLink id when the parameter file has none (SITL's contract: boats
    1..N); a SYSID_THISMAV the GCS stored wins, which is what a boat on the water must do.
    `signing_key` is a fixed key file; without it the key is `signing.key` in `state_dir`.
    """
    params = ParamStore(all_params(), state_dir / "params.parm" if state_dir else None)
    if system_id is not None:
        params.set_default("SYSID_THISMAV", system_id)
    missions = MissionStore(state_dir / "missions.json" if state_dir else None)
    ap = Autopilot(params, boards, clock, missions,
                   home_is_item_zero=Identity.from_params(params).is_ardupilot)
    if state_dir is not None:  # what SARSA(λ) docks learn is kept beside the parameters
        ap.dock_learning.path = state_dir / Q_FILE
    signing = SigningConfig.for_state_dir(state_dir, signing_key)
    return Boat(ap, MavlinkVehicle(ap, router, link_clock, signing), state_dir)


def attach_camera(boat: Boat, bind: StreamBind) -> CameraComponent:
    """The boat's camera on the network, as camera-equipped vehicles have it: its annotated
    view as an MJPEG stream (`companion.video_stream`) and a MAVLink camera component that
    announces it (`autopilot_bridge.camera_component`). The boat's vision must be running;
    `close_camera` stops the server."""
    ap, vehicle = boat.autopilot, boat.vehicle
    if ap.vision is None:
        raise ValueError("a camera stream needs the boat's vision pipeline")
    server = VideoStreamServer(pipeline_view(ap.vision, lambda: dock_loop_name(ap)),
                               snapshot_lookup(ap.vision), bind)
    vehicle.camera = CameraComponent(
        ap, ap.vision, server, vehicle.router, vehicle.signing, vehicle.system_id,
        vehicle.clock, lambda: vehicle.telemetry.build(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT),
        lambda: vehicle.telemetry.build(mavlink.MAVLINK_MSG_ID_ATTITUDE))
    return vehicle.camera


def close_camera(boat: Boat) -> None:
    if boat.vehicle.camera is not None:
        boat.vehicle.camera.server.close()


class Runner:
    """Runs boats and links together until `stop()` or a duration of control time."""

    def __init__(self, router: Router, boats: Sequence[Boat], clock: Clock,
                 speedup: float = 1.0, plant: Plant | None = None,
                 wall: WallClock | None = None, tick_s: float = TICK_S,
                 on_tick: Callable[[], None] | None = None,
                 worker: Worker | None = None) -> None:
        """`clock` is the control clock the boats run on; `plant` advances it (SITL).

        Without a plant the control clock must be the wall clock and `speedup` 1. Slow work
        goes to `worker`: by default a `ThreadWorker` on a boat and, in SITL, a
        `LockstepWorker` that releases results `SLOW_WORK_LATENCY_S` of control time later.
        """
        if not math.isfinite(speedup) or speedup < 0:
            raise ValueError(f"speedup must be a finite number >= 0, not {speedup}")
        if not math.isfinite(tick_s) or tick_s <= 0:
            raise ValueError(f"tick must be a finite number > 0, not {tick_s}")
        if plant is None and speedup != 1.0:
            raise ValueError("without a simulated plant the runner runs in real time only")
        self.router = router
        self.boats = list(boats)
        self.clock = clock
        self.speedup = speedup
        self.plant = plant
        self.wall = wall or WallClock()
        self.tick_s = tick_s
        self.on_tick = on_tick
        self.tick_faults = 0
        self.worker: Worker = worker if worker is not None else (
            LockstepWorker(clock, SLOW_WORK_LATENCY_S) if plant is not None
            else ThreadWorker(clock))
        self._on_result: dict[int, Callable[[Stamped], None]] = {}
        self.timing = LoopTiming()
        """When each tick started on the wall clock: the loop's own rate."""
        self._submitted = self._delivered = 0  # results come back in submission order
        self._stop = False
        self._quiet_until_s = -math.inf
        """At speedup 0, when the idle links are next looked at (wall clock)."""

    def stop(self) -> None:
        """Safe from a signal handler: the loop checks it at least once per wait slice."""
        self._stop = True

    @property
    def stopping(self) -> bool:
        return self._stop

    def step(self) -> None:
        """One tick of control: the plant, then every boat."""
        self.timing.tick(self.wall.now_s())
        if self.plant is not None:
            self.plant.step()
        for result in self.worker.results():
            self._deliver(result)
        for boat in self.boats:
            self._step_boat(boat)
        if self.on_tick is not None:
            try:
                self.on_tick()
            except Exception:  # the simulator's sensors and recorder: never the boats' loop
                self.tick_faults += 1
                if self.tick_faults == 1:
                    log.exception("per-tick hook failed (camera or recorder)")

    def serve(self, timeout_s: float) -> int:
        handled = self.router.poll(max(0.0, timeout_s))
        for boat in self.boats:
            try:
                boat.vehicle.update()
            except Exception:  # a telemetry bug must not take the loop: count, say once
                boat.link_faults += 1
                if boat.link_faults == 1:
                    log.exception("boat %d: telemetry update failed", boat.vehicle.system_id)
        return handled

    def run(self, duration_s: float | None = None) -> None:
        """Until `stop()`, or `duration_s` of control time has passed."""
        if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration must be a finite number > 0, not {duration_s}")
        end = math.inf if duration_s is None else self.clock.now_s() + duration_s
        next_wall = self.wall.now_s()
        while not self._stop and self.clock.now_s() < end - 1e-9:
            self.step()
            if self.speedup == 0:
                self._serve_burst()
                continue
            next_wall += self.tick_s / self.speedup
            now = self.wall.now_s()
            if now - next_wall > FAR_BEHIND_S:
                next_wall = now
            while not self._stop:
                self.serve(min(next_wall - self.wall.now_s(), 0.1))
                if self.wall.now_s() >= next_wall:
                    break
        if self.speedup == 0:
            self._serve_burst(force=True)  # what the last ticks said goes out before we return
        if self.router.tlog:
            self.router.tlog.flush()

    def _serve_burst(self, force: bool = False) -> None:
        """At speedup 0: serve the links, for a burst while a transfer is under way.

        While the links are idle they are looked at every `IDLE_POLL_S` of wall time
        rather than every tick: tens of ticks run per wall millisecond, and a GCS
        neither sees nor sends anything faster than that. `force` serves them now.
        """
        now = self.wall.now_s()
        if not force and now < self._quiet_until_s:
            return
        deadline = now + BURST_BUDGET_S
        handled = self.serve(0.0)
        while (busy := handled or any(b.vehicle.busy for b in self.boats)) and \
                self.wall.now_s() < deadline and not self._stop:
            handled = self.serve(0.0005)
        self._quiet_until_s = -math.inf if busy else self.wall.now_s() + IDLE_POLL_S

    def _step_boat(self, boat: Boat) -> None:
        try:
            boat.autopilot.step()
        except Exception as e:  # one boat's bug must not take the process or the fleet
            boat.faults += 1
            if not boat._faulted:  # the traceback once per run of failures; then count
                log.exception("boat %d: control step failed", boat.vehicle.system_id)
            self._make_safe(boat, e)
        else:
            boat._faulted = False

    @staticmethod
    def _make_safe(boat: Boat, error: Exception) -> None:
        """Thrusters off and HOLD; say so once per run of failures, not every tick."""
        ap = boat.autopilot
        try:
            ap.boards.command_thrusters(0.0, 0.0)
        except Exception:
            log.exception("boat %d: could not stop the thrusters", boat.vehicle.system_id)
        if boat._faulted:
            return
        boat._faulted = True
        try:
            if ap.mode is not Mode.HOLD:
                ap.set_mode(Mode.HOLD)
            ap.say(Severity.CRITICAL, f"Control fault, HOLD: {type(error).__name__}")
        except Exception:
            log.exception("boat %d: could not enter HOLD", boat.vehicle.system_id)

    def submit(self, job: Callable[[], Any], stamp_s: float,
               on_result: Callable[[Stamped], None]) -> bool:
        """Run `job` (for the input captured at `stamp_s`) off the loop; `on_result` gets its
        `Stamped` result on the loop, before the boats' next step. False: the worker is busy
        (drop this frame, as the paper's detector does)."""
        if not self.worker.submit(job, stamp_s):
            return False
        self._on_result[self._submitted] = on_result
        self._submitted += 1
        return True

    def _deliver(self, result: Stamped) -> None:
        on_result = self._on_result.pop(self._delivered)
        self._delivered += 1
        try:
            on_result(result)
        except Exception:
            log.exception("slow-work result handler failed")

    def close(self) -> None:
        self.worker.close()
        self.router.close()
