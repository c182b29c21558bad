"""The simulated water: a pymunk space of boats in an environment, on one clock.

Time advances only through `World.step()`, by a fixed `dt_s` split into sub-steps.
Each boat's sensors fire on exact multiples of their periods on that clock, every
random source is spawned from the world's seed, so the same seed gives the same
trajectory and the same readings, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pymunk

from companion.boards import BatteryReading, ContactReading, SensorFrame, clamp_demand
from companion.clock import SimClock
from companion.geo import LocalFrame
from sim.environment import RHO_WATER_KG_M3, Environment, EnvironmentSpec
from sim.hull import Hull
from sim.hydrodynamics import HullSpec
from sim.scenarios import SCENARIOS
from sim.sensors import CompassModel, GpsModel, ImuModel, SensorSpec, TrueState

DEFAULT_ORIGIN = (30.6190, -96.3390)  # a lake near Texas A&M, where the paper's boats ran


@dataclass(frozen=True)
class WorldSpec:
    origin_lat_deg: float = DEFAULT_ORIGIN[0]
    origin_lon_deg: float = DEFAULT_ORIGIN[1]
    environment: EnvironmentSpec = SCENARIOS["lake"].environment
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
    rng: np.random.Generator
    pending: SensorFrame = field(default_factory=SensorFrame)
    battery_wh: float = 100.0
    capacity_wh: float = 100.0
    accel_body: tuple[float, float] = (0.0, 0.0)
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    roll_rate_rad_s: float = 0.0
    """Euler-angle rates φ̇ and θ̇ of the wave-driven roll and pitch: ground truth."""
    pitch_rate_rad_s: float = 0.0
    wave_tau: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def truth(self, time_s: float) -> TrueState:
        b = self.hull.body
        return TrueState(time_s, b.position.y, b.position.x, (b.velocity.y, b.velocity.x),
                         self.accel_body, self.hull.heading_rad, self.hull.yaw_rate_rad_s,
                         self.roll_rad, self.pitch_rad, self.roll_rate_rad_s,
                         self.pitch_rate_rad_s)

    @property
    def disturbance_m_s2(self) -> tuple[float, float]:
        """What current, wind and waves did to the hull (fwd, stbd), beyond what the
        thrusters alone would do at its velocity over ground: ground truth
        (`Hull.disturbance_m_s2`)."""
        return self.hull.disturbance_m_s2

    @property
    def north_east_m(self) -> tuple[float, float]:
        p = self.hull.body.position
        return p.y, p.x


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
        self.environment = Environment(spec.environment, self._spawn_rng())
        self._pre_step: list[Callable[[float], None]] = []
        self._post_step: list[Callable[[float], None]] = []
        self._every: dict[float, int] = {}
        """Steps between samples, by rate (Hz): `fires` is asked several times a step."""

    def _spawn_rng(self) -> np.random.Generator:
        return np.random.default_rng(self._seed_seq.spawn(1)[0])

    @property
    def time_s(self) -> float:
        return self.clock.now_s()

    @property
    def step_count(self) -> int:
        return self._step_count

    def add_boat(self, north_m: float, east_m: float, heading_rad: float,
                 hull: HullSpec = HullSpec(), sensors: SensorSpec = SensorSpec()) -> SimBoat:
        rng = self._spawn_rng()
        index = len(self.boats)
        boat = SimBoat(index, Hull(self.space, hull, east_m, north_m, heading_rad, index),
                       GpsModel(sensors, self.frame, rng), CompassModel(sensors, rng),
                       ImuModel(sensors, rng), sensors, rng)
        self.boats.append(boat)
        return boat

    def on_substep(self, before: Callable[[float], None] | None = None,
                   after: Callable[[float], None] | None = None) -> None:
        """Hooks for other bodies in the water (booms, oil) that need forces each sub-step."""
        if before:
            self._pre_step.append(before)
        if after:
            self._post_step.append(after)

    def step(self) -> None:
        dt = self.spec.dt_s
        sub_dt = dt / self.spec.substeps
        env = self.environment
        env.step(dt)
        self._wave_forces()
        boats = self.boats
        prev_vel: list[tuple[float, float]] = []
        current, wind = env.current_en_m_s, env.wind_en_m_s
        space_step = self.space.step
        for k in range(self.spec.substeps):
            for boat in boats:
                boat.hull.apply_forces(current, boat.wave_tau, wind)
            if k == 0:  # the velocity at the start of the step, as the hulls just read it
                prev_vel = [boat.hull.velocity_before_step for boat in boats]
            for hook in self._pre_step:
                hook(sub_dt)
            space_step(sub_dt)
            for boat in boats:
                boat.hull.add_sway_added_mass(sub_dt)
            for hook in self._post_step:
                hook(sub_dt)
        self._step_count += 1
        self.clock.advance(dt)
        for boat, (vx0, vy0) in zip(boats, prev_vel, strict=True):
            self._update_boat(boat, dt, vx0, vy0)

    def _wave_forces(self) -> None:
        """Froude–Krylov loads over each hull's footprint, and its roll and pitch."""
        waves = self.environment.waves
        if not self.boats or waves.amplitude_m.size == 0:
            return
        bodies = [b.hull.body for b in self.boats]
        specs = [b.hull.spec for b in self.boats]
        length = np.array([sp.length_m for sp in specs])
        beam = np.array([sp.beam_m for sp in specs])
        mass = np.array([sp.mass_kg for sp in specs])
        loads = waves.hull_loads(
            np.array([b.position.x for b in bodies]), np.array([b.position.y for b in bodies]),
            np.array([tuple(b.velocity) for b in bodies]), np.array([b.angle for b in bodies]),
            np.array([-b.angular_velocity for b in bodies]), length, beam,
            mass / (RHO_WATER_KG_M3 * length * beam),  # the box's draft, floating freely
            mass, self.time_s)
        for i, boat in enumerate(self.boats):
            boat.wave_tau = (float(loads.force_x_n[i]), float(loads.force_y_n[i]),
                             float(loads.moment_n_nm[i]))
            boat.roll_rad, boat.pitch_rad = float(loads.roll_rad[i]), float(loads.pitch_rad[i])
            boat.roll_rate_rad_s = float(loads.roll_rate_rad_s[i])
            boat.pitch_rate_rad_s = float(loads.pitch_rate_rad_s[i])

    def _update_boat(self, boat: SimBoat, dt: float, vx0: float, vy0: float) -> None:
        hull = boat.hull
        b = hull.body
        # The body's state, read once (each read is a call into Chipmunk); velocity and
        # angle as the last sub-step left them, unless a hook may have moved the hull since.
        east, north = b.position
        if self._post_step:
            (vx, vy), angle = b.velocity, b.angle
        else:
            vx, vy, angle = hull.after_step
        c, s = math.cos(angle), math.sin(angle)
        ax, ay = (vx - vx0) / dt, (vy - vy0) / dt
        boat.accel_body = (ax * c + ay * s, ax * s - ay * c)  # `Hull.to_body`, inlined
        t_left, t_right = hull.thrust_n
        power_w = 5.0 + (abs(t_left) * 4.0 + abs(t_right) * 4.0)
        boat.battery_wh = max(0.0, boat.battery_wh - power_w * dt / 3600.0)
        now = self.time_s
        truth = TrueState(now, north, east, (vy, vx), boat.accel_body,
                          (math.pi / 2 - angle) % (2 * math.pi), -b.angular_velocity,
                          boat.roll_rad, boat.pitch_rad, boat.roll_rate_rad_s,
                          boat.pitch_rate_rad_s)
        sp = boat.sensor_spec
        fires = self.fires
        if fires(sp.imu_rate_hz):
            boat.pending.imu.append(boat.imu.sample(truth))
        if fires(sp.compass_rate_hz):
            boat.pending.compass.append(boat.compass.sample(truth))
        if fires(sp.gps_rate_hz):
            boat.pending.gps.append(boat.gps.sample(truth))
        else:
            boat.gps.observe(truth)  # what a later fix will describe, `gps_latency_s` late
        if fires(1.0):
            frac = boat.battery_wh / boat.capacity_wh
            voltage = 13.2 + 3.6 * frac
            boat.pending.battery.append(
                BatteryReading(now, voltage, power_w / voltage, 100.0 * frac))

    def fires(self, rate_hz: float) -> bool:
        """True on the steps where something sampled at `rate_hz` is due."""
        every = self._every.get(rate_hz)
        if every is None:
            every = self._every[rate_hz] = max(1, round(1.0 / (rate_hz * self.spec.dt_s)))
        return self._step_count % every == 0


class SimBoards:
    """The simulator's implementation of the companion's `Boards` seam for one boat."""

    def __init__(self, boat: SimBoat) -> None:
        self.boat = boat
        self.contact: Callable[[], ContactReading] | None = None
        """The contact sensor, once the fleet has one (`sim.sitl` wires it)."""

    def read(self) -> SensorFrame:
        frame, self.boat.pending = self.boat.pending, SensorFrame()
        if self.contact is not None:
            frame.contact.append(self.contact())
        return frame

    def command_thrusters(self, left: float, right: float) -> None:
        self.boat.hull.command = (clamp_demand(left), clamp_demand(right))
