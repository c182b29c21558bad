"""The simulated water: a pymunk space of boats, a steady current and the sensor clocks.

Time advances only through `World.step()`, by a fixed `dt_s`. Each boat's sensors
fire on exact multiples of their periods on that clock, so the same seed gives the
same trajectory and the same readings, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk

from companion.boards import BatteryReading, SensorFrame
from companion.clock import SimClock
from companion.geo import LocalFrame
from sim.hull import Hull, HullSpec, thrust_n
from sim.sensors import CompassModel, GpsModel, ImuModel, SensorSpec, TrueState

DEFAULT_ORIGIN = (30.6190, -96.3390)  # a lake near Texas A&M, where the paper's boats ran


@dataclass(frozen=True)
class WorldSpec:
    origin_lat_deg: float = DEFAULT_ORIGIN[0]
    origin_lon_deg: float = DEFAULT_ORIGIN[1]
    current_en_m_s: tuple[float, float] = (0.05, 0.02)
    dt_s: float = 0.01
    substeps: int = 2


@dataclass
class SimBoat:
    """A boat in the world: its hull, its sensors and what they have read out."""

    index: int
    hull: Hull
    gps: GpsModel
    compass: CompassModel
    imu: ImuModel
    sensor_spec: SensorSpec
    pending: SensorFrame = field(default_factory=SensorFrame)
    battery_wh: float = 100.0
    capacity_wh: float = 100.0
    prev_vel_en: tuple[float, float] = (0.0, 0.0)
    accel_body: tuple[float, float] = (0.0, 0.0)

    def truth(self, time_s: float) -> TrueState:
        b = self.hull.body
        return TrueState(time_s, b.position.y, b.position.x, (b.velocity.y, b.velocity.x),
                         self.accel_body, self.hull.heading_rad, self.hull.yaw_rate_rad_s)


class World:
    def __init__(self, spec: WorldSpec = WorldSpec(), seed: int = 0) -> None:
        self.spec = spec
        self.frame = LocalFrame(spec.origin_lat_deg, spec.origin_lon_deg)
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        self.boats: list[SimBoat] = []
        self.clock = SimClock()
        """Simulated time: what every component in the world, and every autopilot, reads."""
        self._step_count = 0
        self._seed_seq = np.random.SeedSequence(seed)

    def add_boat(self, north_m: float, east_m: float, heading_rad: float,
                 hull: HullSpec = HullSpec(), sensors: SensorSpec = SensorSpec()) -> SimBoat:
        (rng,) = (np.random.default_rng(s) for s in self._seed_seq.spawn(1))
        boat = SimBoat(len(self.boats), Hull(self.space, hull, east_m, north_m, heading_rad),
                       GpsModel(sensors, self.frame, rng), CompassModel(sensors, rng),
                       ImuModel(sensors, rng), sensors)
        self.boats.append(boat)
        return boat

    def step(self) -> None:
        dt = self.spec.dt_s
        sub_dt = dt / self.spec.substeps
        for _ in range(self.spec.substeps):
            for boat in self.boats:
                boat.hull.apply_forces(self.spec.current_en_m_s)
            self.space.step(sub_dt)
        self._step_count += 1
        self.clock.advance(dt)
        for boat in self.boats:
            self._update_boat(boat, dt)

    @property
    def time_s(self) -> float:
        return self.clock.now_s()

    def _update_boat(self, boat: SimBoat, dt: float) -> None:
        b = boat.hull.body
        ax = (b.velocity.x - boat.prev_vel_en[0]) / dt
        ay = (b.velocity.y - boat.prev_vel_en[1]) / dt
        boat.prev_vel_en = (b.velocity.x, b.velocity.y)
        c, s = math.cos(b.angle), math.sin(b.angle)
        boat.accel_body = (ax * c + ay * s, ax * s - ay * c)
        power_w = 5.0 + sum(abs(thrust_n(cmd, boat.hull.spec)) * 4.0 for cmd in boat.hull.command)
        boat.battery_wh = max(0.0, boat.battery_wh - power_w * dt / 3600.0)
        truth = boat.truth(self.time_s)
        sp = boat.sensor_spec
        if self._fires(sp.imu_rate_hz):
            boat.pending.imu.append(boat.imu.sample(truth))
        if self._fires(sp.compass_rate_hz):
            boat.pending.compass.append(boat.compass.sample(truth))
        if self._fires(sp.gps_rate_hz):
            boat.pending.gps.append(boat.gps.sample(truth))
        if self._fires(1.0):
            frac = boat.battery_wh / boat.capacity_wh
            voltage = 13.2 + 3.6 * frac
            boat.pending.battery.append(
                BatteryReading(self.time_s, voltage, power_w / voltage, 100.0 * frac))

    def _fires(self, rate_hz: float) -> bool:
        every = max(1, round(1.0 / (rate_hz * self.spec.dt_s)))
        return self._step_count % every == 0


class SimBoards:
    """The simulator's implementation of the companion's `Boards` seam for one boat."""

    def __init__(self, boat: SimBoat) -> None:
        self.boat = boat

    def read(self) -> SensorFrame:
        frame, self.boat.pending = self.boat.pending, SensorFrame()
        return frame

    def command_thrusters(self, left: float, right: float) -> None:
        self.boat.hull.command = (max(-1.0, min(1.0, left)), max(-1.0, min(1.0, right)))
