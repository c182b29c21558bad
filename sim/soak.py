"""The long soak: hours of simulated time, several boats, a GCS that comes and goes.

Everything runs in one process on the simulated clock, so the run is fast and repeatable:
the world is the runner's plant (`companion.runtime.Runner`, slow work on a
`LockstepWorker`), and the router, the vehicles' streams and retries, and the ground
station all read the world's clock. The one real part in between is the socket: the
boats listen on `udpin:127.0.0.1:PORT` and the ground station (`SoakGcs`) talks to them
through loopback UDP, every datagram passed through `sim.link_emulator.Impairment` (its
pure scheduling core) in simulated time, in both directions.

Over the run the schedule injects, each at seeded times:
- link-loss episodes (both directions lost for `link_loss_s`, longer than a peer's idle
  timeout, so the boats forget the GCS and must take it back);
- GCS reconnects (the GCS closes its socket, waits, and comes back from a new port with a
  new signing link id, as a restarted pymavlink GCS does);
- GPS outages on one boat at a time (no satellites for `gps_outage_s`).

The GCS sends heartbeats at 1 Hz, fetches the parameters after each (re)connect, and,
like an operator, restarts a boat's mission (a signed MISSION_START) when it reports the
mission complete or is out of AUTO. It measures the heartbeat gaps of every boat (the gaps
that overlap an injected episode are reported apart), counts STATUSTEXT by text (so the
failsafes' messages show up once they exist) and COMMAND_ACK results. Every
`sample_every_s` the soak records the process's resident memory and the sizes of the
tables that could grow: parsers and peers per link, signing streams, event queues.
"""

from __future__ import annotations

import gc
import hashlib
import heapq
import itertools
import math
import os
import re
import socket
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.identity import Identity
from autopilot_bridge.link import UdpInLink, free_loopback_port, open_link
from autopilot_bridge.router import Router
from autopilot_bridge.signing import KEY_FILE, SigningConfig, ticks_from_unix_us
from autopilot_bridge.vehicle import MavlinkVehicle
from companion.autopilot import Autopilot
from companion.clock import Clock, WallClock, perf_s
from companion.modes import Mode
from companion.runtime import SLOW_WORK_LATENCY_S, Boat, Runner
from companion.worker import LockstepWorker
from mission import patterns
from mission.items import MissionType
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.link_emulator import Impairment, ImpairmentSpec
from sim.sitl import BOAT_SPACING_M
from sim.world import SimBoards, World, WorldSpec

UDP_MAX = 65535
SOAK_KEY = hashlib.sha256(b"corral soak").digest()  # a test key, not a secret
SOAK_UTC_US = 1_767_225_600 * 1_000_000  # 2026-01-01 UTC: the soak's fixed calendar start
LOST = ImpairmentSpec(loss=1.0)
GCS_SYSTEM, GCS_COMPONENT = 255, 190
HEARTBEAT_PERIOD_S = 1.0
OPERATOR_CHECK_S = 30.0  # how often the "operator" looks for a boat to send back to work
EXCUSE_AFTER_S = 3.0  # an episode's effect on heartbeats lasts this long after it ends
DIGITS = re.compile(r"\d+")  # STATUSTEXT is counted by its words: "ignored # msg(s)"
GCS_PUMP_TICKS = 5  # the GCS reads and writes its socket every this many ticks (50 ms)
EPISODE_TEXT_WINDOW_S = 30.0  # a STATUSTEXT this soon after an episode is put down to it


@dataclass(frozen=True)
class SoakSpec:
    boats: int = 4
    duration_s: float = 7200.0
    seed: int = 1
    signed: bool = True
    """Boats require signing (SIGN_REQUIRE = 1) and the GCS signs everything."""
    link: ImpairmentSpec = field(default_factory=lambda: ImpairmentSpec(
        duplicate=0.01, delay_s=0.02))
    """The link between episodes: late and duplicating, in order (a radio is first in, first
    out), never lost, so a heartbeat gap outside an episode is one the boat did not send,
    not one the air ate. (Signing drops every frame that arrives after a later one of its
    stream, so on a reordering link each reordered frame is lost: a price of signing.)"""
    link_loss_every_s: float = 900.0
    link_loss_s: float = 40.0
    reconnect_every_s: float = 600.0
    reconnect_away_s: float = 5.0
    gps_outage_every_s: float = 1200.0
    gps_outage_s: float = 30.0
    sample_every_s: float = 60.0
    mission_items: int = 12
    leg_m: float = 25.0


@dataclass(frozen=True)
class Sample:
    time_s: float
    rss_mb: float
    python_objects: int
    sizes: dict[str, int]


@dataclass
class HeartbeatLog:
    count: int = 0
    last_s: float | None = None
    max_gap_s: float = 0.0
    """Largest gap between heartbeats that overlaps no injected episode."""
    max_excused_gap_s: float = 0.0
    """Largest gap that overlaps one (link loss, GCS away): expected, reported apart."""


@dataclass
class SoakReport:
    spec: SoakSpec
    samples: list[Sample] = field(default_factory=list)
    heartbeats: dict[int, HeartbeatLog] = field(default_factory=dict)
    statustext: Counter[str] = field(default_factory=Counter)
    """By text, digits as '#': the failsafes' trigger and clear messages land here."""
    mode_changes: Counter[str] = field(default_factory=Counter)
    """"AUTO->HOLD" and so on, as the GCS saw them in HEARTBEAT: the failsafes' actions."""
    health_changes: Counter[str] = field(default_factory=Counter)
    """SYS_STATUS health bits as they went bad ("GPS bad") and came back ("GPS ok")."""
    episode_texts: dict[str, Counter[str]] = field(default_factory=dict)
    """STATUSTEXT heard during an episode of each kind or `EPISODE_TEXT_WINDOW_S` after it:
    which failsafe each injected cause set off and cleared."""
    acks: Counter[str] = field(default_factory=Counter)
    episodes: Counter[str] = field(default_factory=Counter)
    signing_rejected: Counter[str] = field(default_factory=Counter)
    gcs_bad_signatures: int = 0
    missions_started: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf

    def growth(self, name: str) -> float:
        """A table's (or `rss_mb`'s) size at the end less its largest in the first half.

        Tables fill while the run warms up (a peer per link, a stream per GCS); what must
        not happen is that the second half needs more than the first half ever did.
        """
        half = [s for s in self.samples if s.time_s <= self.samples[-1].time_s / 2]
        later = [s for s in self.samples if s.time_s > self.samples[-1].time_s / 2]
        if not half or not later:
            return 0.0

        def value(s: Sample) -> float:
            return s.rss_mb if name == "rss_mb" else float(s.sizes.get(name, 0))

        return max(value(s) for s in later) - max(value(s) for s in half)

    def table(self) -> str:
        first, last = self.samples[0], self.samples[-1]
        peak = {k: max(s.sizes[k] for s in self.samples) for k in last.sizes}
        objects_half = max(s.python_objects for s in self.samples if s.time_s <= last.time_s / 2)
        lines = [f"soak: {self.spec.boats} boats, {self.sim_s / 3600:.2f} simulated h in "
                 f"{self.wall_s:.0f} s wall ({self.real_time_factor:.0f}×), seed "
                 f"{self.spec.seed}, signing {'required' if self.spec.signed else 'off'}",
                 "| quantity | start | end | peak | growth (2nd half − 1st half peak) |",
                 "|---|---|---|---|---|",
                 f"| resident memory (MB) | {first.rss_mb:.1f} | {last.rss_mb:.1f} | "
                 f"{max(s.rss_mb for s in self.samples):.1f} | {self.growth('rss_mb'):+.1f} |",
                 f"| Python objects | {first.python_objects} | {last.python_objects} | "
                 f"{max(s.python_objects for s in self.samples)} | "
                 f"{last.python_objects - objects_half:+d} |"]
        for k in last.sizes:
            lines.append(f"| {k} | {first.sizes[k]} | {last.sizes[k]} | {peak[k]} | "
                         f"{self.growth(k):+.0f} |")
        lines.append("")
        lines.append("| boat | heartbeats | max gap outside episodes (s) | max gap in one (s) |")
        lines.append("|---|---|---|---|")
        for sysid, hb in sorted(self.heartbeats.items()):
            lines.append(f"| {sysid} | {hb.count} | {hb.max_gap_s:.2f} | "
                         f"{hb.max_excused_gap_s:.1f} |")
        lines.append("")
        lines.append("episodes: " + ", ".join(f"{k} {v}" for k, v in sorted(self.episodes.items())))
        lines.append(f"missions restarted by the GCS: {self.missions_started}; COMMAND_ACK: "
                     + ", ".join(f"{k} {v}" for k, v in sorted(self.acks.items())))
        lines.append("signing: boats refused " + (", ".join(
            f"{k} {v}" for k, v in sorted(self.signing_rejected.items())) or "nothing")
            + f"; GCS saw {self.gcs_bad_signatures} bad signatures")
        lines.append("mode changes seen by the GCS: " + (", ".join(
            f"{k} {v}" for k, v in sorted(self.mode_changes.items())) or "none"))
        lines.append("SYS_STATUS health changes: " + (", ".join(
            f"{k} {v}" for k, v in sorted(self.health_changes.items())) or "none"))
        for kind, texts in sorted(self.episode_texts.items()):
            lines.append(f"STATUSTEXT during or just after {kind}: " + ", ".join(
                f"{text!r} {n}" for text, n in texts.most_common(6)))
        lines.append("STATUSTEXT by text (top 15):")
        for text, n in self.statustext.most_common(15):
            lines.append(f"  {n:6d}  {text}")
        return "\n".join(lines)


def resident_mb() -> float:
    """This process's resident set size, from /proc (Linux); NaN elsewhere."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return math.nan
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


class SoakGcs:
    """A ground station on loopback UDP whose air is `Impairment` in simulated time."""

    def __init__(self, vehicle_port: int, clock: Clock, link: ImpairmentSpec,
                 rng: np.random.Generator, key: bytes | None, report: SoakReport) -> None:
        self.vehicle_addr = ("127.0.0.1", vehicle_port)
        self.clock = clock
        self.link = link
        rng_up, rng_down = rng.spawn(2)
        self.to_gcs = Impairment(link, rng_up)
        self.to_vehicle = Impairment(link, rng_down)
        self.key = key
        self.report = report
        self._air: list[tuple[float, int, bool, bytes]] = []  # (release, order, up?, data)
        self._order = itertools.count()
        self._link_ids = itertools.count(1)
        self.sock: socket.socket | None = None
        self.mav: M.MAVLink | None = None
        self._next_heartbeat_s = 0.0
        self._next_check_s = OPERATOR_CHECK_S
        self.boats: dict[int, object] = {}  # system id -> its latest HEARTBEAT
        self.mission_state: dict[int, int] = {}
        self.health: dict[int, int] = {}  # system id -> SYS_STATUS health bits present
        self.connect()

    @property
    def connected(self) -> bool:
        return self.sock is not None

    def connect(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        # One object frames and parses, as in pymavlink's mavutil: the timestamp it signs
        # with adopts the newest one it has heard, as the signing guide asks.
        self.mav = M.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self.mav.robust_parsing = True
        if self.key is not None:
            self.mav.signing.secret_key = self.key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = next(self._link_ids) % 256
        self._next_heartbeat_s = self.clock.now_s()
        for sysid in range(1, len(self.report.heartbeats) + 1):
            self.send(M.MAVLink_param_request_list_message(sysid, 1))

    def disconnect(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None
        self._air = [a for a in self._air if a[2]]  # what was on its way to us is lost

    def lose_link(self, lost: bool) -> None:
        spec = LOST if lost else self.link
        self.to_gcs.spec = spec
        self.to_vehicle.spec = spec

    def send(self, msg: object) -> None:
        if self.sock is None or self.mav is None:
            return
        if self.key is not None:  # and it follows its clock between frames, as QGC's does
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, ticks_from_unix_us(
                SOAK_UTC_US) + int(self.clock.now_s() * 100_000))
        data = msg.pack(self.mav)  # type: ignore[attr-defined]
        for t in self.to_vehicle.schedule(self.clock.now_s(), len(data)):
            heapq.heappush(self._air, (t, next(self._order), False, data))

    def pump(self, excused: bool, episodes: tuple[str, ...] = ()) -> None:
        """Read the socket into the air, release what has landed, speak if it is time."""
        now = self.clock.now_s()
        if self.sock is not None:
            while True:
                try:
                    data = self.sock.recv(UDP_MAX)
                except (BlockingIOError, InterruptedError):
                    break
                except ConnectionRefusedError:
                    continue
                for t in self.to_gcs.schedule(now, len(data)):
                    heapq.heappush(self._air, (t, next(self._order), True, data))
        while self._air and self._air[0][0] <= now:
            _, _, up, data = heapq.heappop(self._air)
            if up:
                self._hear(data, now, excused, episodes)
            elif self.sock is not None:
                try:
                    self.sock.sendto(data, self.vehicle_addr)
                except OSError:
                    pass
        if self.sock is None:
            return
        if now >= self._next_heartbeat_s:
            self._next_heartbeat_s += HEARTBEAT_PERIOD_S
            self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                  0, 0, M.MAV_STATE_ACTIVE, 3))
        if now >= self._next_check_s:
            self._next_check_s += OPERATOR_CHECK_S
            self._send_boats_back_to_work()

    def _hear(self, data: bytes, now_s: float, excused: bool,
              episodes: tuple[str, ...]) -> None:
        assert self.mav is not None
        bad_before = self.mav.signing.badsig_count
        for msg in self.mav.parse_buffer(data) or []:
            kind = msg.get_type()
            sysid = msg.get_srcSystem()
            if kind == "HEARTBEAT":
                self._heartbeat(sysid, now_s, excused)
                before = self.boats.get(sysid)
                if before is not None and before.custom_mode != msg.custom_mode:
                    self.report.mode_changes[f"{_mode_name(before.custom_mode)}->"
                                             f"{_mode_name(msg.custom_mode)}"] += 1
                self.boats[sysid] = msg
            elif kind == "STATUSTEXT":
                text = DIGITS.sub("#", msg.text)
                self.report.statustext[text] += 1
                for episode in episodes:
                    self.report.episode_texts.setdefault(episode, Counter())[text] += 1
            elif kind == "SYS_STATUS":
                self._health(sysid, msg.onboard_control_sensors_present
                             & msg.onboard_control_sensors_health)
            elif kind == "COMMAND_ACK":
                self.report.acks[f"{msg.command}:{msg.result}"] += 1
            elif kind == "MISSION_CURRENT":
                self.mission_state[sysid] = msg.mission_state
        self.report.gcs_bad_signatures += self.mav.signing.badsig_count - bad_before

    def _health(self, sysid: int, healthy: int) -> None:
        before = self.health.get(sysid)
        self.health[sysid] = healthy
        if before is None or before == healthy:
            return
        for bit, entry in M.enums["MAV_SYS_STATUS_SENSOR"].items():
            name = entry.name.removeprefix("MAV_SYS_STATUS_")
            if before & bit and not healthy & bit:
                self.report.health_changes[f"{name} bad"] += 1
            elif healthy & bit and not before & bit:
                self.report.health_changes[f"{name} ok"] += 1

    def _heartbeat(self, sysid: int, now_s: float, excused: bool) -> None:
        hb = self.report.heartbeats.setdefault(sysid, HeartbeatLog())
        hb.count += 1
        if hb.last_s is not None:
            gap = now_s - hb.last_s
            if excused:
                hb.max_excused_gap_s = max(hb.max_excused_gap_s, gap)
            else:
                hb.max_gap_s = max(hb.max_gap_s, gap)
        hb.last_s = now_s

    def forget_gaps(self) -> None:
        """A reconnect: the next heartbeat starts a fresh gap, counted as excused."""
        for hb in self.report.heartbeats.values():
            hb.last_s = None

    def _send_boats_back_to_work(self) -> None:
        for sysid, hb in self.boats.items():
            done = self.mission_state.get(sysid) == M.MISSION_STATE_COMPLETE
            if done or hb.custom_mode != Mode.AUTO:
                self.send(M.MAVLink_command_long_message(
                    sysid, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0))
                self.report.missions_started += 1

    def close(self) -> None:
        self.disconnect()


def _mode_name(custom_mode: int) -> str:
    try:
        return Mode(custom_mode).name
    except ValueError:
        return str(custom_mode)


@dataclass(frozen=True)
class Episode:
    start_s: float
    end_s: float
    kind: str  # "link_loss", "reconnect", "gps_outage"
    boat: int = 0


def schedule(spec: SoakSpec, rng: np.random.Generator) -> list[Episode]:
    """Each kind once per its period, at a seeded time inside the period."""
    out: list[Episode] = []
    for kind, every_s, length_s in (("link_loss", spec.link_loss_every_s, spec.link_loss_s),
                                    ("reconnect", spec.reconnect_every_s,
                                     spec.reconnect_away_s),
                                    ("gps_outage", spec.gps_outage_every_s, spec.gps_outage_s)):
        n = int(spec.duration_s // every_s)
        for k in range(n):
            start = k * every_s + float(rng.uniform(0.2, 0.8)) * (every_s - length_s)
            out.append(Episode(start, start + length_s, kind, k % spec.boats))
    return sorted(out, key=lambda e: e.start_s)


class Soak:
    def __init__(self, spec: SoakSpec, state_dir: Path) -> None:
        self.spec = spec
        self.report = SoakReport(spec)
        rng_gcs, rng_schedule = np.random.default_rng(spec.seed).spawn(2)
        self.world = World(WorldSpec(), seed=spec.seed)
        port = free_loopback_port()
        self.link = open_link(f"udpin:127.0.0.1:{port}")
        clock = self.world.clock
        self.router = Router([self.link], clock)
        self.boats: list[Boat] = []
        frame = self.world.frame
        for i in range(spec.boats):
            sim_boat = self.world.add_boat(0.0, i * BOAT_SPACING_M, 0.0)
            boat_dir = state_dir / f"boat-{i + 1}"
            boat_dir.mkdir(parents=True, exist_ok=True)
            if spec.signed:
                (boat_dir / KEY_FILE).write_text(SOAK_KEY.hex() + "\n")
            boat = self._build(sim_boat, boat_dir, i + 1)
            if spec.signed:
                boat.autopilot.params.set("SIGN_REQUIRE", 1)
            items = patterns.lawnmower(frame, spec.mission_items, east0_m=i * BOAT_SPACING_M,
                                       leg_m=spec.leg_m)
            boat.autopilot.missions.replace(MissionType.MISSION, items)
            boat.autopilot.mission_replaced(MissionType.MISSION)
            self.boats.append(boat)
        for i in range(spec.boats):
            self.report.heartbeats[i + 1] = HeartbeatLog()
        self.gcs = SoakGcs(port, clock, spec.link, rng_gcs, SOAK_KEY if spec.signed else None,
                           self.report)
        self.episodes = schedule(spec, rng_schedule)
        self._pending = list(self.episodes)
        self._active: list[Episode] = []
        self._excused_until_s = -math.inf
        self._recent: list[tuple[str, float]] = []  # (kind, end) of episodes just over
        self._ticks = 0
        self._next_sample_s = 0.0
        self.runner = Runner(self.router, self.boats, clock, speedup=0.0, plant=self.world,
                             wall=WallClock(), tick_s=self.world.spec.dt_s,
                             on_tick=self._tick,
                             worker=LockstepWorker(clock, SLOW_WORK_LATENCY_S))

    def _build(self, sim_boat: object, boat_dir: Path, system_id: int) -> Boat:
        """`runtime.build_boat`, but on a fixed calendar: a rerun signs the same timestamps."""
        clock = self.world.clock
        params = ParamStore(all_params(), boat_dir / "params.parm")
        params.set_default("SYSID_THISMAV", system_id)
        ap = Autopilot(params, SimBoards(sim_boat), clock,  # type: ignore[arg-type]
                       MissionStore(boat_dir / "missions.json"),
                       home_is_item_zero=Identity.from_params(params).is_ardupilot)
        signing = SigningConfig.for_state_dir(boat_dir, unix_us=lambda: SOAK_UTC_US)
        return Boat(ap, MavlinkVehicle(ap, self.router, clock, signing), boat_dir)

    def start_boats(self) -> None:
        for boat in self.boats:
            ap = boat.autopilot
            ap.arm(force=True)
            ap.start_mission()

    def _tick(self) -> None:
        self._ticks += 1
        now = self.world.clock.now_s()
        while self._pending and self._pending[0].start_s <= now:
            self._begin(self._pending.pop(0))
        for ep in [e for e in self._active if e.end_s <= now]:
            self._end(ep)
        if self._ticks % GCS_PUMP_TICKS == 0:
            excused = bool(self._active) or now < self._excused_until_s
            self._recent = [(k, t) for k, t in self._recent
                            if now - t <= EPISODE_TEXT_WINDOW_S]
            kinds = tuple(sorted({e.kind for e in self._active} | {k for k, _ in self._recent}))
            self.gcs.pump(excused, kinds)
        if now >= self._next_sample_s:
            self._next_sample_s += self.spec.sample_every_s
            self.report.samples.append(self.sample(now))

    def _begin(self, ep: Episode) -> None:
        self._active.append(ep)
        self.report.episodes[ep.kind] += 1
        if ep.kind == "link_loss":
            self.gcs.lose_link(True)
        elif ep.kind == "reconnect":
            self.gcs.disconnect()
        elif ep.kind == "gps_outage":
            gps = self.world.boats[ep.boat].gps
            gps.outage_left_s = ep.end_s - ep.start_s
            gps._outage_satellites = 0  # no satellites: no fix at all (the model's own field)

    def _end(self, ep: Episode) -> None:
        self._active.remove(ep)
        self._recent.append((ep.kind, ep.end_s))
        self._excused_until_s = max(self._excused_until_s, ep.end_s + EXCUSE_AFTER_S)
        if ep.kind == "link_loss":
            self.gcs.lose_link(False)
        elif ep.kind == "reconnect":
            self.gcs.forget_gaps()
            self.gcs.connect()

    def sample(self, now_s: float) -> Sample:
        vehicles = [b.vehicle for b in self.boats]
        link = self.link
        sizes = {
            "router parsers": self.router.peers(0),
            "link peers": len(link.peers) if isinstance(link, UdpInLink) else 0,
            "signing streams (max per boat)": max(len(v.signing.streams) for v in vehicles),
            "autopilot events (max per boat)": max(len(b.autopilot.events) for b in self.boats),
            "GCS datagrams in the air": len(self.gcs._air),
        }
        return Sample(now_s, resident_mb(), len(gc.get_objects()), sizes)

    def run(self) -> SoakReport:
        self.start_boats()
        start = perf_s()
        self.runner.run(self.spec.duration_s)
        self.report.wall_s = perf_s() - start
        self.report.sim_s = self.world.clock.now_s()
        self.report.samples.append(self.sample(self.report.sim_s))
        for boat in self.boats:
            self.report.signing_rejected.update(boat.vehicle.signing.stats.rejected)
        return self.report

    def close(self) -> None:
        self.gcs.close()
        self.runner.close()


def run(spec: SoakSpec, state_dir: Path | None = None) -> SoakReport:
    """One soak; state in `state_dir`, or in a temporary directory removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="corral-soak-") as tmp:
        soak = Soak(spec, state_dir or Path(tmp))
        try:
            return soak.run()
        finally:
            soak.close()
