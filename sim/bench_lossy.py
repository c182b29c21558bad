"""`corral bench --lossy`: transfers through the link emulator, Corral beside the reference.

For each loss rate (each way, with 5 % duplication and 5 % reordering each way), with and
without a 57.6 kbit/s bandwidth cap, each client makes `tries` attempts at: a 200-item
mission upload; its download, checked identical; a full parameter download. A row gives
the success rate and the median time of the successful tries. Clients: MAVSDK against
`corral sim` and against the reference vehicle (MAVSDK's own C++ server plugins); and a
plain pymavlink client that retries on its own timer, as the vehicle does.
"""

from __future__ import annotations

import math
import statistics
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import free_loopback_port
from companion.clock import WallClock, perf_s
from params.catalog import all_params
from sim.link_emulator import RADIO_57K6_BYTES_S, ImpairmentSpec, LinkEmulator

MISSION_ITEMS = 200
LOSSES = (0.0, 0.02, 0.10, 0.25)
DUPLICATE = REORDER = 0.05
OPS = ("upload", "download", "params")
TRY_TIMEOUT_S = 60.0  # the pymavlink client gives up on one transfer after this


@dataclass
class Cell:
    """The tries of one client against one vehicle through one emulated link."""

    ok: dict[str, list[float]] = field(default_factory=lambda: {op: [] for op in OPS})
    tries: int = 0

    def add(self, op: str, seconds: float | None) -> None:
        if seconds is not None:
            self.ok[op].append(seconds * 1000.0)

    def text(self, op: str) -> str:
        times = self.ok[op]
        median = f"{statistics.median(times):.0f} ms" if times else "—"
        return f"{len(times)}/{self.tries}, {median}"


def mission_rows() -> list[tuple]:
    """The 200 items as (seq, frame, command, current, autocontinue, p1..p4, x, y, z)."""
    return [(i, 6, 16, 1 if i == 0 else 0, 1, 0.0, 0.0, 0.0, math.nan,
             306190000 + 300 * i, -963390000 + 200 * (i % 2), float(i % 7))
            for i in range(MISSION_ITEMS)]


def same_items(got: list[tuple], want: list[tuple]) -> bool:
    def eq(a: object, b: object) -> bool:
        if isinstance(a, float) and isinstance(b, float):
            return (math.isnan(a) and math.isnan(b)) or a == b
        return a == b
    return len(got) == len(want) and all(
        all(eq(a, b) for a, b in zip(g, w, strict=True)) for g, w in zip(got, want, strict=True))


@contextmanager
def clean_link(emu: LinkEmulator) -> Iterator[None]:
    """The emulator without loss, duplication or reordering for a while (same delay)."""
    specs = emu.to_gcs.spec, emu.to_vehicle.spec
    emu.to_gcs.spec = emu.to_vehicle.spec = ImpairmentSpec(delay_s=specs[0].delay_s)
    try:
        yield
    finally:
        emu.to_gcs.spec, emu.to_vehicle.spec = specs


def _warm_up(action: Callable[[], object], tries: int = 5) -> None:
    for attempt in range(tries):
        try:
            action()
            return
        except Exception:
            if attempt == tries - 1:
                raise


def _timed(fn: Callable[[], bool]) -> float | None:
    t0 = perf_s()
    try:
        ok = fn()
    except Exception:
        return None
    return perf_s() - t0 if ok else None


# ------------------------------------------------------------------ the MAVSDK client
def mavsdk_cell(vehicle_cmd: Callable[[int], list[str]], spec: ImpairmentSpec, seed: int,
                tries: int) -> Cell:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
    from mavsdk.plugins.param import Param

    cell = Cell()
    gcs_port = free_loopback_port()
    with LinkEmulator(gcs_port, spec, spec, seed, WallClock()) as emu:
        proc = subprocess.Popen(vehicle_cmd(emu.vehicle_port), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            mavsdk.add_any_connection(f"udpin://127.0.0.1:{gcs_port}")
            system = mavsdk.first_autopilot(30.0)
            if system is None:
                return cell
            mission, param = MissionRaw(system), Param(system)
            rows = mission_rows()
            items = [MissionItem(*r, 0) for r in rows]
            n_params = len(all_params())

            def download() -> bool:
                got = mission.download_mission()
                return same_items([(i.seq, i.frame, i.command, i.current, i.autocontinue,
                                    i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z)
                                   for i in got], rows)

            def params() -> bool:
                p = param.get_all_params()
                return len(p.int_params) + len(p.float_params) == n_params

            # The download must not hang on the upload before it: the 200 items are
            # stored first over a clean link, so a failed upload leaves them in place.
            with clean_link(emu):
                _warm_up(lambda: mission.upload_mission(items))
            for _ in range(tries):
                cell.tries += 1
                cell.add("upload", _timed(lambda: (mission.upload_mission(items), True)[1]))
                cell.add("download", _timed(download))
                cell.add("params", _timed(params))
        finally:
            mavsdk.destroy()
            proc.terminate()
            proc.wait(timeout=10)
    return cell


# ----------------------------------------------------- a pymavlink client that retries
class RetryingGcs:
    """Plain pymavlink over a UDP socket; re-sends its last request whenever `retry_s`
    passes with no answer, as the vehicle's mission service does."""

    def __init__(self, port: int, retry_s: float) -> None:
        import socket

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.02)
        self.mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True
        self.peer: tuple[str, int] | None = None
        self.retry_s = retry_s
        self.clock = WallClock()

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: object) -> None:
        if self.peer is not None:
            self.sock.sendto(msg.pack(self.mav), self.peer)  # type: ignore[attr-defined]

    def recv(self) -> list:
        try:
            data, self.peer = self.sock.recvfrom(65535)
        except TimeoutError:
            return []
        return [m for m in self.parser.parse_buffer(data) or [] if m.get_srcSystem() == 1
                and m.get_type() != "BAD_DATA"]

    def wait_vehicle(self, timeout_s: float) -> bool:
        end = self.clock.now_s() + timeout_s
        while self.clock.now_s() < end:
            if any(m.get_type() == "HEARTBEAT" for m in self.recv()):
                return True
        return False

    def exchange(self, first: object, on_msg: Callable[[object], object | bool | None]) -> bool:
        """Send `first`; `on_msg` answers each message with the next request to send, True
        when done, False on a refusal, None to ignore. The last request is re-sent on
        silence."""
        last = first
        self.send(last)
        heard_s = self.clock.now_s()
        end = heard_s + TRY_TIMEOUT_S
        while self.clock.now_s() < end:
            for msg in self.recv():
                result = on_msg(msg)
                if result is True or result is False:
                    return result
                if result is not None:
                    last = result
                    self.send(last)
                    heard_s = self.clock.now_s()
            if self.clock.now_s() - heard_s > self.retry_s:
                self.send(last)
                heard_s = self.clock.now_s()
        return False

    def upload(self, rows: list[tuple]) -> bool:
        def on_msg(msg: object) -> object | bool | None:
            kind = msg.get_type()  # type: ignore[attr-defined]
            if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                r = rows[msg.seq]  # type: ignore[attr-defined]
                return M.MAVLink_mission_item_int_message(1, 1, *r[:9], int(r[9]), int(r[10]),
                                                          r[11], 0)
            if kind == "MISSION_ACK":
                return msg.type == M.MAV_MISSION_ACCEPTED  # type: ignore[attr-defined]
            return None
        return self.exchange(M.MAVLink_mission_count_message(1, 1, len(rows), 0), on_msg)

    def download(self, rows: list[tuple]) -> bool:
        got: dict[int, tuple] = {}
        count = [-1]

        def on_msg(msg: object) -> object | bool | None:
            kind = msg.get_type()  # type: ignore[attr-defined]
            if kind == "MISSION_COUNT" and count[0] < 0:
                count[0] = msg.count  # type: ignore[attr-defined]
            elif kind == "MISSION_ITEM_INT":
                m = msg
                if m.seq in got:  # type: ignore[attr-defined]
                    # A duplicate asks nothing (the timer covers a lost answer): asking on
                    # every copy doubled the requests at each duplicated item, a storm of
                    # 140,000 frames a download that filled a 57.6 kbit/s radio.
                    return None
                got[m.seq] = (m.seq, m.frame, m.command, m.current, m.autocontinue,  # type: ignore[attr-defined]
                              m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z)  # type: ignore[attr-defined]
            else:
                return None
            if count[0] < 0:
                return None
            missing = [s for s in range(count[0]) if s not in got]
            if not missing:
                self.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0))
                return True
            return M.MAVLink_mission_request_int_message(1, 1, missing[0], 0)
        ok = self.exchange(M.MAVLink_mission_request_list_message(1, 1, 0), on_msg)
        return ok and same_items([got[s] for s in sorted(got)], rows)

    def params(self, n_params: int) -> bool:
        seen: set[int] = set()
        start = self.clock.now_s()

        asked = [-1]

        def on_msg(msg: object) -> object | bool | None:
            if msg.get_type() == "PARAM_VALUE":  # type: ignore[attr-defined]
                seen.add(msg.param_index)  # type: ignore[attr-defined]
                if len(seen) == n_params:
                    return True
            if self.clock.now_s() - start < 0.5:
                return None  # the listing is still streaming
            missing = next(i for i in range(n_params) if i not in seen)
            if missing == asked[0]:
                return None  # asked already: the timer re-sends it
            asked[0] = missing
            return M.MAVLink_param_request_read_message(1, 1, b"", missing)
        return self.exchange(M.MAVLink_param_request_list_message(1, 1), on_msg)


def pymavlink_cell(vehicle_cmd: Callable[[int], list[str]], spec: ImpairmentSpec, seed: int,
                   tries: int) -> Cell:
    cell = Cell()
    gcs_port = free_loopback_port()
    retry_s = 0.5 if spec.bytes_per_s else 0.25
    with LinkEmulator(gcs_port, spec, spec, seed, WallClock()) as emu:
        gcs = RetryingGcs(gcs_port, retry_s)
        proc = subprocess.Popen(vehicle_cmd(emu.vehicle_port), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            if not gcs.wait_vehicle(30.0):
                return cell
            rows = mission_rows()
            n_params = len(all_params())
            with clean_link(emu):
                gcs.upload(rows)
            for _ in range(tries):
                cell.tries += 1
                cell.add("upload", _timed(lambda: gcs.upload(rows)))
                cell.add("download", _timed(lambda: gcs.download(rows)))
                cell.add("params", _timed(lambda: gcs.params(n_params)))
        finally:
            gcs.close()
            proc.terminate()
            proc.wait(timeout=10)
    return cell


def impairment(loss: float, capped: bool) -> ImpairmentSpec:
    return ImpairmentSpec(loss=loss, duplicate=DUPLICATE, reorder=REORDER, delay_s=0.005,
                          jitter_s=0.002, bytes_per_s=RADIO_57K6_BYTES_S if capped else None)


CLIENTS = ("corral", "reference", "pymavlink")


def cell(client: str, loss: float, capped: bool, seed: int, tries: int) -> Cell:
    """One cell of the table: `client` (one of `CLIENTS`) through one emulated link."""
    from sim.bench import _quiet_mavsdk, corral_command, reference_command

    spec = impairment(loss, capped)
    with tempfile.TemporaryDirectory(prefix="corral-lossy-") as tmp:
        def corral(port: int) -> list[str]:
            return corral_command(port, Path(tmp) / f"p{port}")

        if client == "pymavlink":
            return pymavlink_cell(corral, spec, seed, tries)
        _quiet_mavsdk()
        return mavsdk_cell(corral if client == "corral" else reference_command, spec, seed,
                           tries)


def run(tries: int, radios: tuple[bool, ...] = (False, True), seed: int = 1,
        losses: tuple[float, ...] = LOSSES, jobs: int = 1) -> list[str]:
    """The table rows (Markdown), one per op, loss and bandwidth (`radios`: capped or not).

    `jobs` cells run at once, each in its own process (the transfers wait on the link far
    more than they compute; every cell has its own ports, emulator and seed)."""
    keys = [(client, loss, capped, seed * 100 + i + (50 if capped else 0))
            for capped in radios for i, loss in enumerate(losses) for client in CLIENTS]
    if jobs > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            # The lossiest cells take longest: they go first, so the pool ends together.
            futures = {k: pool.submit(cell, *k, tries)
                       for k in sorted(keys, key=lambda k: (-k[1], k[0] != "corral"))}
            cells = {k: f.result() for k, f in futures.items()}
    else:
        cells = {k: cell(*k, tries) for k in keys}
    lines = ["| link | transfer | Corral, MAVSDK | reference, MAVSDK | Corral, pymavlink "
             "retrying |", "|---|---|---|---|---|"]
    for capped in radios:
        for i, loss in enumerate(losses):
            ours, ref, retrying = (cells[(c, loss, capped, seed * 100 + i + (50 if capped else 0))]
                                   for c in CLIENTS)
            link = f"{loss:.0%} loss{', 57.6 kbit/s' if capped else ''}"
            for op in OPS:
                label = {"upload": f"upload {MISSION_ITEMS}",
                         "download": f"download {MISSION_ITEMS}, identical",
                         "params": "all parameters"}[op]
                lines.append(f"| {link} | {label} | {ours.text(op)} | {ref.text(op)} "
                             f"| {retrying.text(op)} |")
    print("\n".join(lines), flush=True)
    return lines
