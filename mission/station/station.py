"""The station: discover the fleet, move its missions, arm it, start the chain, follow it,
and stop it safely when a boat fails its step.

One object, no thread of its own: `pump(timeout_s)` reads the link once, files every
message (`Fleet`), moves the transfers and command exchanges on, sends the GCS heartbeat,
and appends to `events`. The blocking operations (`upload`, `verify`, `arm`, ...) are
`pump` loops until their exchanges end, so a CLI calls them in turn while a web server
calls `pump` from its own loop and reads `snapshot()` and `events`.

Decisions the issue left open (chain-contract.md "Starting the formation"):
- The start goes once to everybody (target_system 0); a boat that has not acked it within
  `COMMAND_TIMEOUT_S` gets it addressed to it, up to `COMMAND_RETRIES` times. The first
  answer of each boat counts; a DENIED after the boat has left its wait item (its
  MISSION_CURRENT moved on, or its chain state says so) is a copy of a start it already
  took, and counts as started. TEMPORARILY_REJECTED ("not now": still in transit) is asked
  again on the retry timer, as any command's is.
- A failed step is not re-planned around: the station stops the formation safely, every
  boat to LOITER (keep station where it is, so booms already out stay stretched; HOLD would
  let them drift), and says which boat failed and why. Re-planning a ring round a missing
  boat needs spare boom this fleet does not carry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from mission import chain
from mission.dialect import corral
from mission.items import MissionItem
from mission.station.fleet import (
    CHAIN_FAILED,
    CHAIN_LATCHED,
    CHAIN_RING_CLOSED,
    CHAIN_WAITING_START,
    Event,
    Fleet,
)
from mission.station.link import FleetLink
from mission.station.transfer import Download, Transfer, Upload, differences

HEARTBEAT_PERIOD_S = 1.0
COMMAND_TIMEOUT_S = 1.0
COMMAND_RETRIES = 5
TRANSFER_TIMEOUT_S = 60.0
"""A whole fleet's upload or download must end within this (each transfer has its own
retry limit well inside it)."""
FORMATION_MODES = frozenset({M.ROVER_MODE_AUTO, M.ROVER_MODE_DOCK})
"""The modes a boat may be in while it runs its chain steps; any other is a failure."""
FAILURE_SEVERITY = M.MAV_SEVERITY_WARNING
"""A "Chain: ..." STATUSTEXT at this severity or worse is a failed step (the boats'
executor says its failures at WARNING, and its CORRAL_CHAIN_STATUS says FAILED)."""


@dataclass
class CommandExchange:
    """One COMMAND_LONG to one boat until its final COMMAND_ACK (or the retries run out)."""

    target_system: int
    command: int
    params: tuple[float, ...]
    deadline_s: float
    sends: int = 1
    result: int | None = None
    done: bool = False

    def message(self) -> object:
        p = [*self.params, *([0.0] * (7 - len(self.params)))]
        return M.MAVLink_command_long_message(self.target_system, M.MAV_COMP_ID_AUTOPILOT1,
                                              self.command, min(self.sends - 1, 255), *p)


@dataclass
class FormationWatch:
    """The formation as the station follows it, from what the boats report."""

    order: list[int]
    missions: dict[int, list[MissionItem]]
    started_s: float | None = None
    ring_closed_s: float | None = None
    failure: str | None = None
    stopped_s: float | None = None
    dock_items: dict[int, set[int]] = field(default_factory=dict)
    """Per boat, the seqs of its NAV_DOCK and NAV_CLOSE_RING items."""
    close_item: tuple[int, int] | None = None
    """(boat, seq) of the NAV_CLOSE_RING item."""

    def __post_init__(self) -> None:
        for sid, items in self.missions.items():
            docks = {i.seq for i in items if i.command in (chain.NAV_DOCK, chain.NAV_CLOSE_RING)}
            self.dock_items[sid] = docks
            for i in items:
                if i.command == chain.NAV_CLOSE_RING:
                    self.close_item = (sid, i.seq)

    def wait_seq(self, sid: int) -> int | None:
        for i in self.missions.get(sid, []):
            if i.command == chain.WAIT_FORMATION_START:
                return i.seq
        return None


class Station:
    def __init__(self, link: FleetLink, clock: WallClock | None = None,
                 on_event: Callable[[Event], None] | None = None) -> None:
        self.link = link
        self.clock = clock or WallClock()
        self.fleet = Fleet(link.source_system)
        self.events: list[Event] = []
        self.listeners: list[Callable[[Event], None]] = [on_event] if on_event else []
        self.tickers: list[Callable[[], None]] = []
        """Called at the end of every `pump` (a display's refresh, a track recorder)."""
        self.transfers: dict[int, Transfer] = {}
        self.commands: dict[tuple[int, int], CommandExchange] = {}
        self.uploaded: dict[int, list[MissionItem]] = {}
        self.formation: FormationWatch | None = None
        self._next_heartbeat_s = 0.0

    # ------------------------------------------------------------ the loop
    def now_s(self) -> float:
        return self.clock.now_s()

    def pump(self, timeout_s: float = 0.05) -> None:
        """One turn: read the link, file what came, retransmit what is overdue."""
        now = self.now_s()
        if now >= self._next_heartbeat_s:
            self.link.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                       0, 0, M.MAV_STATE_ACTIVE, 3))
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S
        wait = min(timeout_s, max(0.0, self._next_heartbeat_s - now))
        for msg in self.link.receive(wait):
            self._handle(msg, self.now_s())
        now = self.now_s()
        for ev in self.fleet.update(now):
            self._emit(ev)
        for t in self.transfers.values():
            for out in t.update(now):
                self.link.send(out)
        for ex in self.commands.values():
            if not ex.done and now >= ex.deadline_s:
                if ex.sends > COMMAND_RETRIES:
                    ex.done = True  # with the last answer, if any (TEMPORARILY_REJECTED)
                else:
                    ex.sends += 1
                    ex.deadline_s = now + COMMAND_TIMEOUT_S
                    self.link.send(ex.message())
        if self.formation is not None:
            self._follow(now)
        for tick in self.tickers:
            tick()

    def run_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        end = self.now_s() + timeout_s
        while not done():
            if self.now_s() >= end:
                return False
            self.pump(0.05)
        return True

    def _handle(self, msg: object, now_s: float) -> None:
        for ev in self.fleet.handle(msg, now_s):
            self._emit(ev)
        sid = msg.get_srcSystem()  # type: ignore[attr-defined]
        t = self.transfers.get(sid)
        if t is not None:
            for out in t.handle(msg, now_s):  # type: ignore[attr-defined]
                self.link.send(out)
        if msg.get_type() == "COMMAND_ACK":  # type: ignore[attr-defined]
            # target_system is a MAVLink 2 extension: a MAVLink 1 ACK has none (0).
            if getattr(msg, "target_system", 0) not in (0, self.link.source_system):
                return  # another GCS's answer
            ex = self.commands.get((sid, msg.command))  # type: ignore[attr-defined]
            if ex is None or ex.done:
                return
            if msg.result == M.MAV_RESULT_IN_PROGRESS:  # type: ignore[attr-defined]
                ex.deadline_s = now_s + COMMAND_TIMEOUT_S * 5
                return
            ex.result = msg.result  # type: ignore[attr-defined]
            if ex.result == M.MAV_RESULT_TEMPORARILY_REJECTED and ex.sends <= COMMAND_RETRIES:
                return  # "not now": the retry timer asks again (the last answer stands)
            ex.done = True

    def _emit(self, ev: Event) -> None:
        self.events.append(ev)
        for listener in self.listeners:
            listener(ev)

    def say(self, text: str, severity: int = M.MAV_SEVERITY_INFO, system_id: int = 0) -> None:
        """The station's own entries on the timeline (system id 0)."""
        self._emit(Event(self.now_s(), system_id, "station", text, severity))

    def snapshot(self) -> dict:
        """Everything a display needs, as plain data (JSON-ready)."""
        f = self.formation
        formation = None
        if f is not None:
            formation = {"order": f.order, "started_s": f.started_s,
                         "ring_closed_s": f.ring_closed_s, "failure": f.failure,
                         "stopped_s": f.stopped_s, "dockings": self.dockings()}
        boats = self.fleet.snapshot()
        for b in boats:
            b["step"] = self.step_name(b["system_id"])
        return {"t_s": round(self.now_s(), 3), "boats": boats, "formation": formation,
                "events": len(self.events)}

    def step_name(self, sid: int) -> str:
        """The boat's current mission item as "seq/total NAME" (from the mission uploaded)."""
        boat = self.fleet.boats.get(sid)
        if boat is None or boat.mission_seq is None:
            return "-"
        items = self.uploaded.get(sid, [])
        seq = boat.mission_seq
        total = boat.mission_total if boat.mission_total is not None else len(items)
        name = ""
        if 0 <= seq < len(items):
            e = corral.enums["MAV_CMD"].get(items[seq].command)
            name = " " + (e.name.removeprefix("MAV_CMD_").removeprefix("CORRAL_") if e else
                          str(items[seq].command))
        return f"{seq}/{total}{name}"

    # ------------------------------------------------------------ discovery
    def discover(self, count: int | None, timeout_s: float, ready: bool = True) -> list[int]:
        """Wait for `count` boats (None: whoever speaks within the time) with a position,
        and, if `ready`, passing their pre-arm checks. Their system ids, sorted."""
        def found() -> list[int]:
            return sorted(s for s, b in self.fleet.boats.items()
                          if not b.lost and b.lat_deg is not None and (b.ready_to_arm or not ready))
        if count is None:
            self.run_until(lambda: False, timeout_s)
        else:
            self.run_until(lambda: len(found()) >= count, timeout_s)
        ids = found()
        self.say(f"discovered {len(ids)} boat(s): {', '.join(map(str, ids)) or 'none'}")
        return ids

    # ------------------------------------------------------------ missions
    def _run_transfers(self, transfers: dict[int, Transfer], timeout_s: float) -> None:
        now = self.now_s()
        self.transfers = dict(transfers)
        for t in transfers.values():
            for out in t.start(now):  # type: ignore[attr-defined]
                self.link.send(out)
        self.run_until(lambda: all(t.done for t in transfers.values()), timeout_s)
        self.transfers = {}

    def upload(self, missions: dict[int, list[MissionItem]],
               timeout_s: float = TRANSFER_TIMEOUT_S) -> dict[int, Upload]:
        """Upload each boat's mission, all at once; each Upload says how it ended."""
        ups = {sid: Upload(sid, items) for sid, items in missions.items()}
        self._run_transfers(ups, timeout_s)  # type: ignore[arg-type]
        for sid, up in ups.items():
            if up.ok:
                self.uploaded[sid] = up.items
                self.say(f"boat {sid}: mission of {len(up.items)} items accepted "
                         f"({up.retransmissions} retransmissions)", system_id=sid)
            else:
                self.say(f"boat {sid}: upload failed: {up.error or 'timed out'}",
                         M.MAV_SEVERITY_ERROR, sid)
        return ups

    def download(self, sids: list[int], timeout_s: float = TRANSFER_TIMEOUT_S
                 ) -> dict[int, Download]:
        downs = {sid: Download(sid) for sid in sids}
        self._run_transfers(downs, timeout_s)  # type: ignore[arg-type]
        return downs

    def verify(self, missions: dict[int, list[MissionItem]]) -> dict[int, list[str]]:
        """Download every mission back and compare it with what was sent, as the wire
        carries it: per boat the differences (empty: identical)."""
        downs = self.download(sorted(missions))
        out: dict[int, list[str]] = {}
        for sid, items in missions.items():
            d = downs[sid]
            out[sid] = differences(items, d.items) if d.ok else [d.error or "download failed"]
            if out[sid]:
                self.say(f"boat {sid}: mission NOT as uploaded: {out[sid][0]}",
                         M.MAV_SEVERITY_ERROR, sid)
            else:
                self.say(f"boat {sid}: mission downloads back identical", system_id=sid)
        return out

    # ------------------------------------------------------------ commands
    def command(self, sids: list[int], command: int, *params: float, broadcast: bool = False,
                timeout_s: float = COMMAND_TIMEOUT_S * (COMMAND_RETRIES + 2)
                ) -> dict[int, int | None]:
        """One command to several boats at once, each retried until it acks; the
        MAV_RESULT per boat (None: no answer). `broadcast` sends it first to system 0."""
        now = self.now_s()
        exchanges = {}
        for sid in sids:
            ex = CommandExchange(sid, command, params, now + COMMAND_TIMEOUT_S)
            self.commands[(sid, command)] = ex
            exchanges[sid] = ex
            if not broadcast:
                self.link.send(ex.message())
        if broadcast:
            p = [*params, *([0.0] * (7 - len(params)))]
            self.link.send(M.MAVLink_command_long_message(0, 0, command, 0, *p))
        self.run_until(lambda: all(e.done for e in exchanges.values()), timeout_s)
        for sid in sids:
            self.commands.pop((sid, command), None)
        return {sid: ex.result for sid, ex in exchanges.items()}

    def arm(self, sids: list[int]) -> dict[int, int | None]:
        return self._said("arm", sids, self.command(
            sids, M.MAV_CMD_COMPONENT_ARM_DISARM, 1))

    def start_missions(self, sids: list[int]) -> dict[int, int | None]:
        """MISSION_START: AUTO from the mission's first item."""
        return self._said("AUTO (mission start)", sids, self.command(
            sids, M.MAV_CMD_MISSION_START, 0, 0))

    def set_mode(self, sids: list[int], custom_mode: int) -> dict[int, int | None]:
        return self.command(sids, M.MAV_CMD_DO_SET_MODE,
                            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)

    def start_formation(self, sids: list[int], formation_id: int = 1) -> dict[int, bool]:
        """The chain-formation start (MAV_CMD_CORRAL_WAIT_FORMATION_START as COMMAND_LONG):
        per boat, whether it took it."""
        if self.formation is not None:  # watched from the moment the start goes out
            self.formation.started_s = self.now_s()
        results = self.command(sids, chain.WAIT_FORMATION_START, float(formation_id),
                               broadcast=True)
        took = {}
        for sid, r in results.items():
            took[sid] = r == M.MAV_RESULT_ACCEPTED or (r is not None and self._past_wait(sid))
            name = "no answer" if r is None else _result_name(r)
            self.say(f"boat {sid}: formation start {name}"
                     + ("" if took[sid] else " (not started)"),
                     M.MAV_SEVERITY_INFO if took[sid] else M.MAV_SEVERITY_WARNING, sid)
        return took

    def _past_wait(self, sid: int) -> bool:
        boat = self.fleet.boats.get(sid)
        if boat is None:
            return False
        if boat.chain is not None and boat.chain.state not in (0, CHAIN_WAITING_START):
            return True
        wait = self.formation.wait_seq(sid) if self.formation else None
        return wait is not None and boat.mission_seq is not None and boat.mission_seq > wait

    def _said(self, what: str, sids: list[int], results: dict[int, int | None]
              ) -> dict[int, int | None]:
        for sid in sids:
            r = results[sid]
            ok = r == M.MAV_RESULT_ACCEPTED
            self.say(f"boat {sid}: {what} {'no answer' if r is None else _result_name(r)}",
                     M.MAV_SEVERITY_INFO if ok else M.MAV_SEVERITY_WARNING, sid)
        return results

    def stop_safely(self, reason: str) -> dict[int, int | None]:
        """Every boat to LOITER (HOLD where LOITER is refused), and say why."""
        sids = sorted(self.fleet.boats)
        self.say(f"STOPPING the formation: {reason}; all boats to LOITER",
                 M.MAV_SEVERITY_CRITICAL)
        results = self.set_mode(sids, M.ROVER_MODE_LOITER)
        refused = [s for s, r in results.items() if r != M.MAV_RESULT_ACCEPTED]
        if refused:
            for s, r in self.set_mode(refused, M.ROVER_MODE_HOLD).items():
                results[s] = r
        for s, r in results.items():
            if r != M.MAV_RESULT_ACCEPTED:
                self.say(f"boat {s}: did not take LOITER or HOLD "
                         f"({'no answer' if r is None else _result_name(r)})",
                         M.MAV_SEVERITY_CRITICAL, s)
        if self.formation is not None:
            self.formation.stopped_s = self.now_s()
        return results

    # ------------------------------------------------------------ the formation
    def watch_formation(self, order: list[int], missions: dict[int, list[MissionItem]]
                        ) -> FormationWatch:
        """Follow these boats' chain from now on (`pump` checks it every turn)."""
        self.formation = FormationWatch(order, missions)
        self._seen_events = len(self.events)
        return self.formation

    def _follow(self, now_s: float) -> None:
        f = self.formation
        assert f is not None
        new = self.events[self._seen_events:]
        self._seen_events = len(self.events)
        if f.ring_closed_s is None and self._ring_closed():
            f.ring_closed_s = now_s
            self.say("RING CLOSED: the boom encloses the spill")
        if f.failure is not None or f.started_s is None:
            return
        reason = None
        for ev in new:  # what a boat said
            if ev.system_id in f.missions and ev.kind == "text" \
                    and ev.severity <= FAILURE_SEVERITY and "Chain:" in ev.text:
                reason = ev.text
                break
        for sid in f.order:  # and what its state says now
            if reason is not None:
                break
            b = self.fleet.boats.get(sid)
            if b is None:
                reason = f"boat {sid} never heard"
            elif b.lost:
                reason = f"boat {sid}: link lost"
            elif b.chain is not None and b.chain.state == CHAIN_FAILED:
                reason = f"boat {sid}: chain step {b.chain.seq} FAILED"
            elif (f.stopped_s is None and b.last_heartbeat_s is not None
                  and b.last_heartbeat_s > f.started_s and b.custom_mode not in FORMATION_MODES):
                reason = f"boat {sid}: mode {b.mode}, out of its chain steps"
        if reason is not None:
            f.failure = reason
            self.say(f"boat failed its step: {reason}", M.MAV_SEVERITY_CRITICAL)
            self.stop_safely(reason)

    def _ring_closed(self) -> bool:
        f = self.formation
        assert f is not None
        for sid in f.missions:
            b = self.fleet.boats.get(sid)
            if b is not None and b.chain is not None and b.chain.state == CHAIN_RING_CLOSED:
                return True
        if f.close_item is not None:
            sid, seq = f.close_item
            b = self.fleet.boats.get(sid)
            return b is not None and seq in b.reached
        return False

    def dockings(self) -> dict[str, int]:
        """Dockings tried (a dock item became current) and succeeded (reached, or a latch
        reported), over the formation's boats."""
        f = self.formation
        tried = succeeded = 0
        if f is None:
            return {"tried": 0, "succeeded": 0}
        for sid, docks in f.dock_items.items():
            b = self.fleet.boats.get(sid)
            if b is None:
                continue
            tried += len(docks & (b.visited | set(b.reached)))
            succeeded += len(docks & set(b.reached))
        return {"tried": tried, "succeeded": succeeded}

    def latched_boats(self) -> list[int]:
        return [s for s, b in self.fleet.boats.items()
                if b.chain is not None and b.chain.state in (CHAIN_LATCHED, CHAIN_RING_CLOSED)]

    def close(self) -> None:
        self.link.close()


def _result_name(result: int) -> str:
    e = M.enums["MAV_RESULT"].get(result)
    return e.name.removeprefix("MAV_RESULT_") if e else str(result)

