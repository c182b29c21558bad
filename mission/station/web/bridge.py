"""The web page's one way into the station core: a `Station` on its own thread, its picture
as the page's JSON in metres, and the operator's commands run one after another.

Everything that touches the station happens on the bridge's thread: its `pump` loop, the
commands (the station's blocking calls pump while they wait, so the picture keeps moving;
a pause or a recall runs inside the running command's pumping rather than after it),
and the snapshots, which the station's `tickers` hook builds at `STATE_HZ` at the end of a
pump. Other threads only `subscribe`, `submit` and read the last published state.

What this module assumes of the station core (the only place that does; fix drift here):
- `mission.station.link.FleetLink(url)`: `send(msg)`, `receive(timeout_s)`, `close()`,
  `source_system`; the bridge wraps it (`TapLink`) to see what the core does not file.
- `mission.station.station.Station(link, clock=None, on_event=None)`: `pump(timeout_s)`,
  `tickers` and `listeners` (lists of callables), `events`, `snapshot()` -> {t_s, boats:
  [BoatState.to_dict() + step], formation}, `upload(missions)` -> {sid: Upload(.ok,
  .error)}, `verify(missions)` -> {sid: [differences]}, `watch_formation(order, missions)`,
  `arm(sids)`, `start_missions(sids)`, `set_mode(sids, custom_mode)`,
  `start_formation(sids, formation_id)` -> {sid: bool}, `say(text, severity, system_id)`,
  `now_s()`, `close()`.
- `mission.station.planning`: `RegionSpec(name, circle=, geojson=, outline=)`,
  `plan_formation(spec, boats, boom_length_m, boom_count, formation_id, current_toward_rad)`
  -> (StationPlan, FormationPlan), `PlanningUnavailable`, `read_plan_dir(path)`;
  `StationPlan` has order, stations {sid: (lat, lon)}, missions, region [(lat, lon)],
  boom_length_m, formation_id.
- `mission.station.fleet.Event.to_dict()`.

Camera views: the vehicle takes MAV_CMD_IMAGE_START_CAPTURE and writes an annotated JPEG
(detector's box white, tracker's red) into its own snapshot folder; nothing carries the
picture back over MAVLink yet (no CAMERA_IMAGE_CAPTURED, and the vehicle's FTP serves only
its metadata). So the bridge asks for a capture at `CAMERA_FPS` and, when it is given the
folder the vehicles write to (`frames_dir`: `corral sim --state-dir`, the simulator on
this machine), reads the newest picture from there. The range comes over MAVLink
(LANDING_TARGET, asked for with SET_MESSAGE_INTERVAL while the view is open), the active
loop from the boat's chain state (DOCK_APPROACH: loop B, DOCK_SERVO: loop A).

Booms and oil: only from the simulator's recording (`truth_dir`, `corral sim --record`),
i.e. in the demo; the station itself cannot know them.
"""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from companion.geo import LocalFrame

log = logging.getLogger("corral.station.web")

STATE_HZ = 5.0
"""Snapshots a second to every page: the boats report position at about 4 Hz."""
TRUTH_HZ = 1.0
CAMERA_FPS = 2.0
"""Captures a second asked of a boat whose view is open (each is a full JPEG on disk)."""
CAMERA_REFUSED_RETRY_S = 10.0
"""How often a boat that refused captures is asked again while its view stays open."""
LANDING_TARGET_INTERVAL_US = 200_000
EVENTS_KEPT = 300
ROUND_M = 2  # centimetres

LOOP_BY_CHAIN_STATE = {"DOCK_APPROACH": "B", "DOCK_SERVO": "A"}
"""The paper's outer loops (Fig. 7): B steers on the partner's GPS position, A on the camera."""

Listener = Callable[[str, object], None]
"""(kind, payload): "state" and "truth" (JSON text), "event" (dict), "frame" ((sid, JPEG
bytes)). A command's answer goes to the `reply` given with it."""


class CommandRefused(ValueError):
    """The bridge will not run this command (bad arguments, nothing planned, read-only)."""


# ------------------------------------------------------------------ what the core does not file
class TapLink:
    """The station's link, with every received message shown to `on_message` first."""

    def __init__(self, inner, on_message: Callable[[object], None]) -> None:  # type: ignore[no-untyped-def]
        self.inner = inner
        self.on_message = on_message

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self.inner, name)

    def send(self, msg: object) -> None:
        self.inner.send(msg)

    def receive(self, timeout_s: float) -> list[object]:
        msgs = self.inner.receive(timeout_s)
        for m in msgs:
            self.on_message(m)
        return msgs

    def close(self) -> None:
        self.inner.close()


@dataclass
class CameraFeed:
    system_id: int
    watchers: set[str] = field(default_factory=set)
    next_capture_s: float = 0.0
    captures: int = 0
    frames: int = 0
    last_file: str | None = None
    answer: str | None = None
    """The vehicle's answer to the capture command (ACCEPTED, UNSUPPORTED, ...)."""


@dataclass
class Target:
    """A boat's LANDING_TARGET: what its vision sees of its partner."""

    distance_m: float
    t_s: float


# ------------------------------------------------------------------ ground truth (demo only)
class TruthTail:
    """Booms and oil from a `corral sim --record DIR` recording, read as it grows
    (formation.jsonl, docs/world-file.md), in the recording's east/north metres."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._offset = 0
        self._partial = b""
        self.origin: tuple[float, float] | None = None
        self.booms: list[dict] = []
        self.oil_en_m: list[tuple[float, float]] = []
        self.ring_closed: bool | None = None
        self.contained_fraction: float | None = None
        self.t_s: float | None = None

    def poll(self) -> bool:
        """Read what was appended; whether anything new came."""
        if self.origin is None:
            try:
                meta = json.loads((self.directory / "meta.json").read_text())
                lat, lon = meta["origin_lat_lon_deg"]
                self.origin = (float(lat), float(lon))
            except (OSError, ValueError, KeyError, TypeError):
                return False
        try:
            with open(self.directory / "formation.jsonl", "rb") as f:
                f.seek(self._offset)
                data = f.read()
        except OSError:
            return False
        if not data:
            return False
        self._offset += len(data)
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        new = False
        for line in lines:
            try:
                d = json.loads(line)
            except ValueError:
                continue
            if "booms" in d:
                self.booms, self.t_s, new = d["booms"], d.get("t"), True
            if d.get("oil_en_m") is not None:
                self.oil_en_m = [tuple(p) for p in d["oil_en_m"]]
                self.ring_closed = d.get("ring_closed")
                self.contained_fraction = d.get("contained_fraction")
        return new


# ------------------------------------------------------------------ the bridge
@dataclass
class Job:
    command: str
    args: dict
    who: str
    client: str
    reply: Callable[[dict], None] | None


class StationBridge:
    """The station for the page. `owned`: the bridge made the station and pumps it;
    otherwise (`attach`) someone else pumps it (`corral demo --web`) and the page only
    watches (no fleet commands, camera views yes)."""

    def __init__(self, station, *, owned: bool, reference: tuple[float, float] | None = None,  # type: ignore[no-untyped-def]
                 frames_dir: Path | None = None, truth_dir: Path | None = None,
                 clock: WallClock | None = None, state_hz: float = STATE_HZ) -> None:
        self.station = station
        self.owned = owned
        self.clock = clock or station.clock
        self.frame = LocalFrame(*reference) if reference is not None else None
        self.frames_dir = frames_dir
        self.truth = TruthTail(truth_dir) if truth_dir is not None else None
        self.state_period_s = 1.0 / state_hz
        self.plan = None  # a mission.station.planning.StationPlan
        self.plan_note = ""
        self.targets: dict[int, Target] = {}
        self.cameras: dict[int, CameraFeed] = {}
        self._camera_lock = threading.Lock()
        self._listeners: list[Listener] = []
        self._jobs: queue.Queue[Job] = queue.Queue()
        self._urgent: queue.Queue[Job] = queue.Queue()
        self._running: Job | None = None
        self._urgent_running = False
        self.history: deque[dict] = deque(maxlen=EVENTS_KEPT)
        self._history_lock = threading.Lock()
        self.state_json = "{}"
        self.states_published = 0
        self._next_state_s = 0.0
        self._next_truth_s = 0.0
        self._truth_json: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        station.tickers.append(self._tick)
        station.listeners.append(self._on_event)
        for ev in station.events:
            self.history.append(ev.to_dict())
        self.state_json = json.dumps(self.state())  # before the first tick, too

    # ------------------------------------------------------------ making one
    @classmethod
    def open(cls, link_url: str, **kw) -> StationBridge:  # type: ignore[no-untyped-def]
        """A station of its own on `link_url`, pumped by the bridge's thread (`start`)."""
        from mission.station.link import FleetLink
        from mission.station.station import Station

        holder: list[StationBridge] = []
        link = TapLink(FleetLink(link_url), lambda m: holder[0]._on_message(m))
        bridge = cls(Station(link), owned=True, **kw)
        holder.append(bridge)
        return bridge

    @classmethod
    def attach(cls, station, **kw) -> StationBridge:  # type: ignore[no-untyped-def]
        """Watch a station someone else pumps. Its link is tapped for the camera's range."""
        bridge = cls(station, owned=False, **kw)
        station.link = TapLink(station.link, bridge._on_message)
        return bridge

    def start(self) -> StationBridge:
        if self.owned:
            self._thread = threading.Thread(target=self._run, name="station", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        if self.owned:
            self.station.close()

    # ------------------------------------------------------------ other threads' side
    def subscribe(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def unsubscribe(self, listener: Listener) -> None:
        if listener in self._listeners:
            self._listeners.remove(listener)

    def submit(self, command: str, args: dict, who: str, client: str,
               reply: Callable[[dict], None] | None = None) -> None:
        """Queue a command for the station's thread (camera views start at once)."""
        if command == "camera":
            reply_d = self._camera(args, client)
            if reply:
                reply(reply_d)
            return
        if command not in FLEET_COMMANDS:
            raise CommandRefused(f"unknown command {command!r}")
        if not self.owned:
            raise CommandRefused("this station is driven by another program (corral demo): "
                                 "the page only watches")
        job = Job(command, args, who, client, reply)
        (self._urgent if command in URGENT else self._jobs).put(job)

    def drop_client(self, client: str) -> None:
        """A page went away: close the camera views only it watched."""
        with self._camera_lock:
            for sid in list(self.cameras):
                self.cameras[sid].watchers.discard(client)

    # ------------------------------------------------------------ the station's thread
    def _run(self) -> None:
        while not self._stop.is_set():
            job = _take(self._urgent) or _take(self._jobs)
            if job is not None:
                self._do(job)
            self.station.pump(0.05)

    def _urgent_now(self) -> None:
        """A pause or a recall does not wait for the command running (an upload can take
        a minute): it runs inside that command's own pumping. Only commands that are
        plain COMMAND_LONG exchanges are urgent, so no mission transfer is disturbed."""
        if self._running is None or self._urgent_running:
            return
        job = _take(self._urgent)
        if job is None:
            return
        self._urgent_running = True
        try:
            self._do(job)
        finally:
            self._urgent_running = False

    def _publish(self, kind: str, payload: object) -> None:
        for listener in list(self._listeners):
            try:
                listener(kind, payload)
            except Exception:  # one broken page must not stop the station
                log.exception("listener failed on %s", kind)

    def events_so_far(self) -> list[dict]:
        """The timeline kept so far (any thread)."""
        with self._history_lock:
            return list(self.history)

    def _on_event(self, ev) -> None:  # type: ignore[no-untyped-def]
        d = ev.to_dict()
        with self._history_lock:
            self.history.append(d)
        self._publish("event", d)

    def _on_message(self, msg: object) -> None:
        kind = msg.get_type()  # type: ignore[attr-defined]
        sid = msg.get_srcSystem()  # type: ignore[attr-defined]
        if kind == "LANDING_TARGET":
            self.targets[sid] = Target(float(msg.distance), self.clock.now_s())  # type: ignore[attr-defined]
        elif kind == "COMMAND_ACK" and msg.command == M.MAV_CMD_IMAGE_START_CAPTURE:  # type: ignore[attr-defined]
            feed = self.cameras.get(sid)
            if feed is not None:
                e = M.enums["MAV_RESULT"].get(msg.result)  # type: ignore[attr-defined]
                feed.answer = e.name.removeprefix("MAV_RESULT_") if e else str(msg.result)  # type: ignore[attr-defined]

    def _tick(self) -> None:
        """After every pump: the snapshot at STATE_HZ, the truth, the camera captures."""
        now = self.clock.now_s()
        self._urgent_now()
        self._camera_tick(now)
        if self.truth is not None and now >= self._next_truth_s:
            self._next_truth_s = now + 1.0 / TRUTH_HZ
            if self.truth.poll():
                self._truth_json = json.dumps(self._truth_payload())
                self._publish("truth", self._truth_json)
        if now < self._next_state_s:
            return
        # on the period's grid (not "now + period"), so pump granularity does not slow it
        self._next_state_s = max(self._next_state_s + self.state_period_s, now)
        self.state_json = json.dumps(self.state())
        self.states_published += 1
        self._publish("state", self.state_json)

    # ------------------------------------------------------------ the page's picture
    def _en(self, lat: float, lon: float) -> list[float]:
        assert self.frame is not None
        n, e = self.frame.to_ne_m(lat, lon)
        return [round(e, ROUND_M), round(n, ROUND_M)]

    def state(self) -> dict:
        """The page's picture: boats, plan and formation in metres east/north of the
        reference point (the first boat heard, unless given)."""
        snap = self.station.snapshot()
        boats_in = snap["boats"]
        if self.frame is None:
            for b in boats_in:
                if b["lat_deg"] is not None:
                    self.frame = LocalFrame(b["lat_deg"], b["lon_deg"])
                    break
        now = self.clock.now_s()
        boats = []
        for b in boats_in:
            chain = b.get("chain")
            state_name = chain["state_name"] if chain else None
            target = self.targets.get(b["system_id"])
            if target is not None and now - target.t_s > 2.0:
                target = None
            boats.append({
                "system_id": b["system_id"], "mode": b["mode"], "armed": b["armed"],
                "en_m": None if b["lat_deg"] is None or self.frame is None else
                self._en(b["lat_deg"], b["lon_deg"]),
                "heading_deg": b["heading_deg"], "speed_m_s": b["ground_speed_m_s"],
                "boot_s": b.get("boot_s"),
                "battery_pct": b["battery_pct"], "battery_v": b["battery_v"],
                "link_quality": b["link_quality"], "lost": b["lost"],
                "ready": b["ready_to_arm"], "step": b.get("step", "-"),
                "chain": None if chain is None else {
                    "state": state_name, "partner": chain["partner"],
                    "progress": chain["progress"]},
                "loop": LOOP_BY_CHAIN_STATE.get(state_name or "", "-"),
                "range_m": None if target is None or not target.distance_m > 0 else
                round(target.distance_m, 2),
                "last_text": b["last_text"],
            })
        with self._camera_lock:
            cams = {str(s): {"answer": c.answer, "frames": c.frames, "captures": c.captures,
                             "frames_reachable": self.frames_dir is not None}
                    for s, c in self.cameras.items() if c.watchers}
        return {"type": "state", "t_s": snap["t_s"], "seq": self.states_published,
                "reference": None if self.frame is None else
                [self.frame.origin_lat_deg, self.frame.origin_lon_deg],
                "boats": boats, "formation": snap.get("formation"),
                "plan": self._plan_payload(), "cameras": cams,
                "busy": None if self._running is None else self._running.command,
                "queued": self._jobs.qsize() + self._urgent.qsize(),
                "commands_open": self.owned}

    def _plan_payload(self) -> dict | None:
        p = self.plan
        if p is None or self.frame is None:
            return None
        return {"order": p.order, "formation_id": p.formation_id,
                "boom_length_m": p.boom_length_m,
                "stations": {str(s): self._en(*ll) for s, ll in p.stations.items()},
                "region": [self._en(*ll) for ll in p.region], "note": self.plan_note}

    def _truth_payload(self) -> dict:
        t = self.truth
        assert t is not None and t.origin is not None
        out = {"type": "truth", "t_s": t.t_s, "booms": [], "oil": [],
               "ring_closed": t.ring_closed, "contained_fraction": t.contained_fraction}
        if self.frame is None:
            return out
        sim = LocalFrame(*t.origin)

        def en(p) -> list[float]:  # type: ignore[no-untyped-def]
            return self._en(*sim.to_lat_lon(p[1], p[0]))  # the recording is (east, north)

        out["booms"] = [{"giver": b.get("giver"), "receiver": b.get("receiver"),
                         "points": [en(p) for p in b.get("points_en_m", [])]}
                        for b in t.booms]
        out["oil"] = [en(p) for p in t.oil_en_m]
        return out

    def truth_json(self) -> str | None:
        return self._truth_json

    # ------------------------------------------------------------ commands
    def _do(self, job: Job) -> None:
        outer = self._running
        self._running = job
        try:
            text = FLEET_COMMANDS[job.command](self, job)
            result = {"ok": True, "text": text}
        except CommandRefused as e:
            result = {"ok": False, "text": str(e)}
        except ValueError as e:  # the planner's and the formats' clear errors
            result = {"ok": False, "text": str(e)}
        except Exception as e:  # a bug must not kill the station's thread
            log.exception("command %s failed", job.command)
            result = {"ok": False, "text": f"{type(e).__name__}: {e}"}
        finally:
            self._running = outer
        if not result["ok"]:
            self.station.say(f"{job.who}: {job.command} refused: {result['text']}",
                             M.MAV_SEVERITY_WARNING)
        result.update(type="result", command=job.command, client=job.client)
        if job.reply is not None:
            job.reply(result)

    def _sids(self, args: dict) -> list[int]:
        if args.get("system_ids"):
            try:
                return sorted(int(s) for s in args["system_ids"])
            except (TypeError, ValueError) as e:
                raise CommandRefused(f"system_ids: {args['system_ids']!r}") from e
        if self.plan is not None:
            return sorted(self.plan.missions)
        sids = sorted(s for s, b in self.station.fleet.boats.items() if not b.lost)
        if not sids:
            raise CommandRefused("no boat heard")
        return sids

    def _needs_plan(self):  # type: ignore[no-untyped-def]
        if self.plan is None:
            raise CommandRefused("nothing planned yet: draw the spill and plan first")
        return self.plan

    def _cmd_plan(self, job: Job) -> str:
        from mission.station import planning

        if self.frame is None:
            raise CommandRefused("no reference point yet (no boat heard)")
        a = job.args
        spill = a.get("spill") or {}
        kind = spill.get("kind")
        name = str(spill.get("name") or "spill")
        try:
            if kind == "circle":
                lat, lon = self.frame.to_lat_lon(float(spill["north_m"]), float(spill["east_m"]))
                spec = planning.RegionSpec(name, circle=(lat, lon, float(spill["radius_m"])))
            elif kind == "polygon":
                pts = [self.frame.to_lat_lon(float(n), float(e)) for e, n in spill["points_en_m"]]
                spec = planning.RegionSpec(name, outline=tuple(pts))
            elif kind == "geojson":
                if not isinstance(spill.get("doc"), dict):
                    raise CommandRefused("spill.doc: a GeoJSON object is needed")
                spec = planning.RegionSpec(name, geojson=spill["doc"])
            else:
                raise CommandRefused(f"spill.kind: {kind!r}, want circle, polygon or geojson")
            boom_m = float(a.get("boom_length_m", 0))
            toward = a.get("current_toward_deg")
            toward_rad = None if toward in (None, "") else math.radians(float(toward))
            fid = int(a.get("formation_id", 1))
        except (KeyError, TypeError, ValueError) as e:
            raise CommandRefused(f"bad plan arguments: {type(e).__name__} {e}") from e
        if not (math.isfinite(boom_m) and boom_m > 0):
            raise CommandRefused(f"boom_length_m: {boom_m} must be > 0")
        boats = [(s, b.lat_deg, b.lon_deg) for s, b in sorted(self.station.fleet.boats.items())
                 if not b.lost and b.lat_deg is not None]
        try:
            plan, _ = planning.plan_formation(spec, boats, boom_m, len(boats), fid, toward_rad)
        except planning.PlanningUnavailable as e:
            raise CommandRefused(str(e)) from e
        self.plan = plan
        self.plan_note = (f"{len(boats)} boats, boom {boom_m:g} m, chain "
                          f"{' → '.join(map(str, plan.order))} → {plan.order[0]}")
        self.station.say(f"{job.who}: planned {self.plan_note}")
        return self.plan_note

    def _cmd_upload(self, job: Job) -> str:
        plan = self._needs_plan()
        self.station.say(f"{job.who}: upload {len(plan.missions)} missions")
        ups = self.station.upload(plan.missions)
        bad = {s: u.error or "timed out" for s, u in ups.items() if not u.ok}
        if bad:
            raise CommandRefused(f"upload failed: {bad}")
        diffs = self.station.verify(plan.missions)
        differ = {s: d[0] for s, d in diffs.items() if d}
        if differ:
            raise CommandRefused(f"missions differ after download: {differ}")
        self.station.watch_formation(plan.order, plan.missions)
        return f"{len(plan.missions)} missions uploaded and downloaded back identical"

    def _commanded(self, job: Job, what: str, results: dict) -> str:
        ok = [s for s, r in results.items() if r == M.MAV_RESULT_ACCEPTED or r is True]
        if len(ok) != len(results):
            raise CommandRefused(f"{what}: accepted by {ok} of {sorted(results)}")
        return f"{what}: accepted by {ok}"

    def _cmd_arm(self, job: Job) -> str:
        sids = self._sids(job.args)
        self.station.say(f"{job.who}: arm {sids}")
        return self._commanded(job, "arm", self.station.arm(sids))

    def _cmd_auto(self, job: Job) -> str:
        sids = self._sids(job.args)
        self.station.say(f"{job.who}: AUTO (to the stations) {sids}")
        return self._commanded(job, "AUTO", self.station.start_missions(sids))

    def _cmd_start(self, job: Job) -> str:
        plan = self._needs_plan()
        sids = sorted(plan.missions)
        self.station.say(f"{job.who}: CHAIN FORMATION START {sids}")
        return self._commanded(job, "formation start",
                               self.station.start_formation(sids, plan.formation_id))

    def _cmd_pause(self, job: Job) -> str:
        sids = self._sids(job.args)
        self.station.say(f"{job.who}: pause {sids}: LOITER (keep station)",
                         M.MAV_SEVERITY_NOTICE)
        return self._commanded(job, "LOITER", self.station.set_mode(sids, M.ROVER_MODE_LOITER))

    def _cmd_resume(self, job: Job) -> str:
        sids = self._sids(job.args)
        self.station.say(f"{job.who}: resume {sids}: AUTO")
        return self._commanded(job, "AUTO", self.station.set_mode(sids, M.ROVER_MODE_AUTO))

    def _cmd_recall(self, job: Job) -> str:
        sids = self._sids(job.args)
        self.station.say(f"{job.who}: RECALL {sids}: RTL", M.MAV_SEVERITY_WARNING)
        return self._commanded(job, "RTL", self.station.set_mode(sids, M.ROVER_MODE_RTL))

    # ------------------------------------------------------------ camera views
    def _camera(self, args: dict, client: str) -> dict:
        try:
            sid = int(args["system_id"])
            on = bool(args.get("on", True))
        except (KeyError, TypeError, ValueError) as e:
            raise CommandRefused(f"camera: system_id needed ({e})") from e
        with self._camera_lock:
            feed = self.cameras.setdefault(sid, CameraFeed(sid))
            if on:
                feed.watchers.add(client)
            else:
                feed.watchers.discard(client)
        note = "" if self.frames_dir is not None else (
            "; the picture itself does not come over MAVLink: this station was not given "
            "the vehicles' snapshot folder (--frames-dir), so only range and loop show")
        return {"type": "result", "command": "camera", "ok": True, "client": client,
                "text": f"camera of boat {sid} {'on' if on else 'off'}{note}"}

    def _camera_tick(self, now_s: float) -> None:
        with self._camera_lock:
            feeds = list(self.cameras.values())
        for feed in feeds:
            active = bool(feed.watchers)
            if (active and feed.captures == 0) or (not active and feed.captures > 0):
                self._landing_target_interval(feed.system_id, active)
            if not active:
                feed.captures = 0
                continue
            if now_s >= feed.next_capture_s:
                # a boat that refused (no camera snapshots there) is asked again only
                # now and then: each refusal is a STATUSTEXT on the timeline
                refused = feed.answer not in (None, "ACCEPTED", "IN_PROGRESS")
                feed.next_capture_s = now_s + (CAMERA_REFUSED_RETRY_S if refused
                                               else 1.0 / CAMERA_FPS)
                feed.captures += 1
                self.station.link.send(M.MAVLink_command_long_message(
                    feed.system_id, M.MAV_COMP_ID_AUTOPILOT1, M.MAV_CMD_IMAGE_START_CAPTURE,
                    0, 0, 0, 1, 0, 0, 0, 0))
                self._send_newest_frame(feed)

    def _landing_target_interval(self, sid: int, on: bool) -> None:
        interval = float(LANDING_TARGET_INTERVAL_US) if on else -1.0
        self.station.link.send(M.MAVLink_command_long_message(
            sid, M.MAV_COMP_ID_AUTOPILOT1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            float(M.MAVLINK_MSG_ID_LANDING_TARGET), interval, 0, 0, 0, 0, 0))

    def _send_newest_frame(self, feed: CameraFeed) -> None:
        if self.frames_dir is None:
            return
        folder = self.frames_dir / f"boat-{feed.system_id}" / "vision"
        try:
            newest = max(folder.glob("vision-*.jpg"), default=None)
        except OSError:
            return
        if newest is None or newest.name == feed.last_file:
            return
        try:
            data = newest.read_bytes()
        except OSError:
            return
        if not data.endswith(b"\xff\xd9"):  # still being written: the next tick takes it
            return
        feed.last_file = newest.name
        feed.frames += 1
        self._publish("frame", (feed.system_id, data))

    # ------------------------------------------------------------ a plan made elsewhere
    def show_plan(self, plan, note: str = "") -> None:  # type: ignore[no-untyped-def]
        """Show a StationPlan someone else made (the demo's), as if planned here."""
        self.plan = plan
        self.plan_note = note or (f"{len(plan.order)} boats, boom {plan.boom_length_m:g} m, "
                                  f"chain {' → '.join(map(str, plan.order))} → {plan.order[0]}")
        if self.frame is None and plan.region:
            lat = sum(p[0] for p in plan.region) / len(plan.region)
            lon = sum(p[1] for p in plan.region) / len(plan.region)
            self.frame = LocalFrame(lat, lon)

    def load_plan_dir(self, path: Path) -> None:
        from mission.station import planning

        self.show_plan(planning.read_plan_dir(path), f"from {path}")


def _take(q: queue.Queue[Job]) -> Job | None:
    try:
        return q.get_nowait()
    except queue.Empty:
        return None


FLEET_COMMANDS: dict[str, Callable[[StationBridge, Job], str]] = {
    "plan": StationBridge._cmd_plan, "upload": StationBridge._cmd_upload,
    "arm": StationBridge._cmd_arm, "auto": StationBridge._cmd_auto,
    "start": StationBridge._cmd_start, "pause": StationBridge._cmd_pause,
    "resume": StationBridge._cmd_resume, "recall": StationBridge._cmd_recall,
}
URGENT = frozenset({"pause", "recall"})
"""Commands that go ahead of the queue, and run even while another command runs."""
DANGEROUS = frozenset({"arm", "auto", "start", "resume", "recall"})
"""Commands the page asks to confirm, and the server takes only with `confirmed: true`."""
