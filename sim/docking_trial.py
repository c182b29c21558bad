"""One docking trial on the whole stack: two SITL boats, rendered cameras, the vision
pipeline, the autopilot's DOCK mode, the simulator's contact sensor.

The trial of `corral experiment docking` (and of the speed sweep in
docs/docking.md): boat 1 is told to dock with boat 2 through `Autopilot.dock`, the
method the MAVLink dock command calls (the command protocol itself is tested in
tests/sitl/test_docking_sitl.py; here no GCS link is opened, which keeps a trial
free of wall-clock link timing). Boat 2 is unarmed: it drifts freely with the
current and the wind, and in calm water with the velocity it is given at the start.

The start, drawn from the trial's seed (`draw_start`): boat 2 `GAP_M` (4 m, centre to
centre) from boat 1 at a bearing within ±`BEARING_DEG` of north, boat 1 heading north
turned by up to ±`HEADING_DEG` (so the partner is seen up to 20° off the image
centre), boat 2 heading north by up to ±`PARTNER_HEADING_DEG` (its transom, which
carries its marker, towards boat 1), and boat 2's drift velocity normal with deviation
`DRIFT_M_S` per axis. `WARMUP_S` of simulated time pass (GPS fix, home, the partner's
position heard, the disturbance filter healthy: measured at 0.5, 0.6 and 3.0 s), the
boats are put back in the drawn pose (`place`), and the dock is commanded.

Truth for the figures is the simulator's, never the controller's: the centroid error
is where the renderer drew the partner in each frame (its box's centre, less the
injected image noise), while loop A steers and the partner is `NEAR_M` or more from the
lens; contact is the contact sensor's first touch of the two hulls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from autopilot_bridge.link import free_loopback_port, open_link
from companion.camera import CameraConfig
from companion.clock import thread_cpu_s
from companion.docking.dock_mode import LAW_SARSA
from sim.camera import CameraFrame
from sim.fleet import Contact
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl

GAP_M = 4.0
BEARING_DEG = 8.0
HEADING_DEG = 12.0
PARTNER_HEADING_DEG = 20.0
DRIFT_M_S = 0.05
WARMUP_S = 3.5
DOCK_TIMEOUT_S = 30.0
NEAR_M = 1.0
"""The error is scored from this far out: nearer, the hull fills the frame (the vision's
range is None, `docs/docking.md`) and a hand's width of lateral offset is 100 px."""


@dataclass(frozen=True)
class Start:
    bearing_rad: float
    heading_rad: float
    partner_heading_rad: float
    drift_m_s: tuple[float, float]


@dataclass(frozen=True)
class TrialSpec:
    law: int
    """DOCK_LAW: 0 IBVS, 1 PID, 2 SARSA(λ)."""
    dist_enable: bool
    scenario: str
    seed: int
    params: tuple[tuple[str, float], ...] = ()
    """Parameter overrides for the docking boat, (name, value)."""
    q_table: tuple[tuple[float, ...], ...] | None = None
    """The SARSA table to start from (None: the boat's own, H on a fresh boat)."""


@dataclass
class TrialResult:
    spec: TrialSpec
    success: bool
    reason: str
    time_s: float | None
    """From the dock command to the first hull contact (None: no contact)."""
    error_px: list[tuple[float, float]] = field(default_factory=list)
    """(time from the command, true centroid error) of each frame while loop A steered."""
    seen_px: list[tuple[float, float]] = field(default_factory=list)
    """(time, the error the controller saw): each fresh vision report."""
    q_trace: list[tuple[float, float]] = field(default_factory=list)
    """(time, Q(s, a) of the action taken), SARSA only (the paper's Fig. 12)."""
    q_table: tuple[tuple[float, ...], ...] | None = None
    """The SARSA table after the trial (what the next trial of a chain starts from)."""
    contact_speed_m_s: float | None = None
    """The hulls' closing speed at first contact (the contact sensor's)."""
    cpu_s: float = 0.0
    """CPU time the trial took (its thread's): the grid's cost, whatever else loads the
    machine."""

    @property
    def rms_error_px(self) -> float:
        e = [v for _, v in self.error_px]
        return float(np.sqrt(np.mean(np.square(e)))) if e else math.nan

    @property
    def oscillation_px(self) -> float:
        return oscillation_amplitude([v for _, v in self.error_px])

    @property
    def q_variance(self) -> float:
        q = [v for _, v in self.q_trace]
        return float(np.var(q)) if q else math.nan


def oscillation_amplitude(signal: list[float], hysteresis: float = 5.0) -> float:
    """Half the mean swing between successive turning points of `signal`.

    A turning point counts once the signal has come back from it by more than
    `hysteresis` (jitter below that is not an oscillation); 0 when it never turns
    back. The paper compares its controllers by "the relative amplitudes" of the
    centroid error (Fig. 13, 15): this is that amplitude, peak to peak over two.
    """
    turns: list[float] = []
    hi = lo = signal[0] if signal else 0.0
    rising: bool | None = None  # unknown until the signal has moved by the hysteresis
    for v in signal[1:]:
        hi, lo = max(hi, v), min(lo, v)
        if rising is not False and hi - v > hysteresis:  # came down from a peak
            if rising is not None:  # the start is no turning point
                turns.append(hi)
            rising, lo = False, v
        elif rising is not True and v - lo > hysteresis:  # came up from a trough
            if rising is not None:
                turns.append(lo)
            rising, hi = True, v
    swings = np.abs(np.diff(turns))
    return float(np.mean(swings) / 2) if len(swings) else 0.0


def draw_start(seed: int) -> Start:
    rng = np.random.default_rng([seed, 0xD0C])
    return Start(math.radians(rng.uniform(-BEARING_DEG, BEARING_DEG)),
                 math.radians(rng.uniform(-HEADING_DEG, HEADING_DEG)),
                 math.radians(rng.uniform(-PARTNER_HEADING_DEG, PARTNER_HEADING_DEG)),
                 tuple(rng.normal(0.0, DRIFT_M_S, 2)))  # type: ignore[arg-type]


def place(sitl: Sitl, start: Start) -> None:
    """Boat 2 `GAP_M` from boat 1 at the start's bearing, both at the start's headings
    (the world is east, north; heading clockwise from north, pymunk's angle anticlockwise
    from east). Boat 1 stays where it is and both keep the velocity the water has given
    them, boat 2 with its drift added: placed again at the end of the warm-up, so the
    start pose is the drawn one and not what the warm-up's drift made of it, while the
    GPS, which sees boat 1 where it was, has nothing to jump by."""
    b1, b2 = (b.hull for b in sitl.world.boats)
    x, y = b1.body.position
    b2_pos = (x + GAP_M * math.sin(start.bearing_rad), y + GAP_M * math.cos(start.bearing_rad))
    v1 = tuple(b1.body.velocity)
    v2 = (v1[0] + start.drift_m_s[0], v1[1] + start.drift_m_s[1])
    for hull, pos, heading, vel in ((b1, (x, y), start.heading_rad, v1),
                                    (b2, b2_pos, start.partner_heading_rad, v2)):
        hull.body.position = pos
        hull.body.angle = math.pi / 2 - heading
        hull.body.velocity = vel
        hull.body.angular_velocity = 0.0
        hull.after_step = (*vel, hull.body.angle)


class FrameTruth:
    """Where the renderer drew the partner in each of boat 1's frames: the horizontal
    centre of its box less the image centre and less the injected noise (what a perfect
    detector would report), with its range; read off the frames as they are pushed to
    the vision's frame source."""

    def __init__(self, sitl: Sitl, camera: CameraConfig) -> None:
        self.samples: list[tuple[float, float, float]] = []  # (time, error px, range m)
        self.half_width_px = camera.width_px / 2
        source = sitl.frame_sources[0]
        push = source.push

        def record(frame: CameraFrame) -> None:
            for t in frame.targets:
                if t.boat_index == 1:
                    x0, _, x1, _ = t.bbox_px
                    self.samples.append((frame.time_s, (x0 + x1) / 2 - self.half_width_px
                                         - t.injected_error_px, t.range_m))
            push(frame)

        source.push = record  # type: ignore[method-assign]


def tick(sitl: Sitl) -> None:
    """One lock-step tick, then the boats' MAVLink side at once.

    With no GCS on the link, the boats' telemetry (the partner's GLOBAL_POSITION_INT that
    loop B steers by) is sent on the simulated clock and served every tick, so what boat 1
    hears, and when, depends on the seed alone; `Sitl.run` serves on the wall clock, as a
    real GCS needs, and that would make loop B's inputs depend on machine load.
    """
    sitl.step()
    sitl.serve(0.0)


def run_trial(spec: TrialSpec, state_dir: Path | None = None) -> TrialResult:
    """One seeded dock; deterministic for a given spec. `state_dir`: the boats' state
    (boat 1's SARSA table is `boat-1/dock_q.txt` there); None keeps it in memory."""
    sink = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")  # the streams need a link
    cpu0 = thread_cpu_s()
    sitl = Sitl(2, [sink], seed=spec.seed, speedup=0.0, vision=True, state_dir=state_dir,
                scenario=SCENARIOS[spec.scenario], gps_outages_per_h=0.0)
    for boat in sitl.boats:  # telemetry on simulated time, served every tick: see `tick`
        boat.vehicle.clock = sitl.world.clock
    # The partner is passive (the paper's target "floating on the surface not executing any
    # motor commands"): it looks for nobody, so its camera and vision are not run.
    sitl.boats[1].autopilot.vision = None
    del sitl.cameras[1:], sitl.frame_sources[1:]
    try:
        result = _run(sitl, spec)
    finally:
        sitl.close()
    result.cpu_s = thread_cpu_s() - cpu0
    return result


def _run(sitl: Sitl, spec: TrialSpec) -> TrialResult:
    ap = sitl.boats[0].autopilot
    for name, value in spec.params:
        ap.params.set(name, value)
    ap.params.set("DOCK_LAW", spec.law)
    ap.params.set("DIST_ENABLE", int(spec.dist_enable))
    ap.dock_learning.rng = np.random.default_rng([spec.seed, 0x5A25A])
    if spec.q_table is not None:
        ap.dock_learning.table = np.array(spec.q_table)
    start = draw_start(spec.seed)
    place(sitl, start)
    truth = FrameTruth(sitl, CameraConfig.from_params(ap.params))
    while sitl.world.time_s < WARMUP_S - 1e-9:
        tick(sitl)
    place(sitl, start)
    tick(sitl)
    if not ap.arm().accepted:
        return TrialResult(spec, False, "could not arm", None)
    outcome = ap.dock(2, DOCK_TIMEOUT_S)
    if not outcome.accepted:
        return TrialResult(spec, False, f"dock refused: {outcome}", None)
    t0 = sitl.world.time_s
    dock = ap.dock_loop
    result = TrialResult(spec, False, "", None)
    contact: Contact | None = None
    in_a: list[tuple[float, float]] = []  # spans of time loop A steered
    while dock.end is None and sitl.world.time_s - t0 < DOCK_TIMEOUT_S + 1.0:
        tick(sitl)
        now = sitl.world.time_s
        if contact is None:
            contact = next((c for c in sitl.contacts.events if c.boats == (0, 1)), None)
        if dock.switch.loop.value == "A":
            if in_a and in_a[-1][1] >= now - 2 * sitl.world.spec.dt_s:
                in_a[-1] = (in_a[-1][0], now)
            else:
                in_a.append((now, now))
    result.reason = dock.end.reason if dock.end else "trial ran out"
    result.success = bool(dock.end and dock.end.success and contact is not None)
    if contact is not None:
        result.time_s = contact.time_s - t0
        result.contact_speed_m_s = contact.closing_speed_m_s
    result.seen_px = [(t - t0, e) for t, e in dock.seen_px]
    result.error_px = [(t - t0, e) for t, e, r in truth.samples
                       if r >= NEAR_M and any(a <= t <= b for a, b in in_a)]
    servo = dock.sarsa
    if servo is not None:
        result.q_trace = [(t - t0, q) for t, q in servo.q_trace]
        result.q_table = tuple(tuple(float(v) for v in row) for row in servo.learner.q)
    return result


def chain(specs: list[TrialSpec]) -> list[TrialResult]:
    """Trials one after another on one learner: each starts from the table the last one
    left (the paper's trials improve over time). A fresh simulator each time."""
    results: list[TrialResult] = []
    q = specs[0].q_table if specs else None
    for spec in specs:
        r = run_trial(replace(spec, q_table=q))
        if spec.law == LAW_SARSA:
            q = r.q_table
        results.append(r)
    return results
