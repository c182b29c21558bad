"""What the web tests run against: `corral station serve` as a process (as an operator
starts it), headless Debian Chromium through Playwright, and a fleet of MAVLink boats
for the load measurement."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from companion.geo import LocalFrame

ROOT = Path(__file__).resolve().parents[2]
ARTEFACTS = ROOT / "tmp" / "artefacts" / "web"
"""Screenshots and logs of the browser tests (not committed: /tmp/ is in .gitignore)."""
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
"""Without the background-networking flags Chromium keeps dialling Google on a closed
network (/work/.library/env/machines/python.md)."""
BROWSER_MISSING = ("Debian's Chromium is not installed (/usr/bin/chromium): "
                   "apt-get install chromium chromium-driver (`make browser` does it as root)")
TOKEN = "web-test-token-0123"


class ServeProcess:
    """`corral station serve` on a free port, its URL read from what it prints."""

    def __init__(self, link_port: int, workdir: Path, *extra: str) -> None:
        workdir.mkdir(parents=True, exist_ok=True)
        token_file = workdir / "token"
        token_file.write_text(TOKEN + "\n")
        self.log_path = workdir / "serve.log"
        self.command_log = workdir / "commands.log"
        self.args = [sys.executable, "-m", "mission.station.web.cli",
                     "--link", f"udpin:127.0.0.1:{link_port}", "--port", "0",
                     "--token-file", str(token_file), "--log", str(self.command_log), *extra]
        self.proc: subprocess.Popen[str] | None = None
        self.url = ""

    def start(self, timeout_s: float = 30.0) -> ServeProcess:
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        found = threading.Event()

        def read() -> None:
            assert self.proc is not None and self.proc.stdout is not None
            with open(self.log_path, "w") as log:
                for line in self.proc.stdout:
                    log.write(line)
                    log.flush()
                    lines.append(line)
                    m = re.search(r"open (http://\S+)", line)
                    if m and not found.is_set():
                        self.url = m.group(1)
                        found.set()

        threading.Thread(target=read, daemon=True).start()
        if not found.wait(timeout_s):
            self.stop()
            raise RuntimeError("corral station serve did not start:\n" + "".join(lines))
        return self

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def launch_browser(playwright):  # type: ignore[no-untyped-def]
    """Debian's Chromium; Playwright's own browsers are never fetched. Playwright gives
    every launch a fresh empty profile (--user-data-dir) of its own."""
    if not CHROMIUM.exists() or shutil.which(str(CHROMIUM)) is None:
        raise RuntimeError(BROWSER_MISSING)
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)


class MavlinkFleet:
    """N boats speaking MAVLink to a station's UDP port, each from its own system id:
    HEARTBEAT and SYS_STATUS at 1 Hz, GLOBAL_POSITION_INT at `position_hz`, each boat
    going round its own circle. The load for the page's update-rate measurement; what the
    station decodes of it is checked against `position_ne_m`."""

    def __init__(self, port: int, boats: int, origin: tuple[float, float],
                 position_hz: float = 4.0, clock: WallClock | None = None) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", dialect="all")
        self.encoders = []
        for sid in range(1, boats + 1):
            mav = M.MAVLink(self.conn, srcSystem=sid, srcComponent=1)
            self.encoders.append(mav)
        self.frame = LocalFrame(*origin)
        self.position_hz = position_hz
        self.clock = clock or WallClock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.sent_positions = 0

    def position_ne_m(self, sid: int, t_s: float) -> tuple[float, float]:
        """Boat `sid` on a 5 m circle round (north 20·row, east 20·column), 0.1 rad/s."""
        row, col = divmod(sid - 1, 10)
        a = 0.1 * t_s + sid
        return 20.0 * row + 5.0 * math.cos(a), 20.0 * col + 5.0 * math.sin(a)

    def heading_deg(self, t_s: float, sid: int) -> float:
        return math.degrees(0.1 * t_s + sid + math.pi / 2) % 360.0

    def _send_position(self, mav, sid: int, t_s: float) -> None:  # type: ignore[no-untyped-def]
        n, e = self.position_ne_m(sid, t_s)
        lat, lon = self.frame.to_lat_lon(n, e)
        mav.global_position_int_send(int(t_s * 1000), round(lat * 1e7), round(lon * 1e7),
                                     0, 0, 0, 0, 0, round(self.heading_deg(t_s, sid) * 100))
        self.sent_positions += 1

    def _run(self) -> None:
        period = 1.0 / self.position_hz
        next_slow = 0.0
        while not self._stop.is_set():
            t = self.clock.now_s()
            slow = t >= next_slow
            if slow:
                next_slow = t + 1.0
            for sid, mav in enumerate(self.encoders, start=1):
                if slow:
                    mav.heartbeat_send(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC,
                                       M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.ROVER_MODE_HOLD,
                                       M.MAV_STATE_STANDBY)
                    mav.sys_status_send(0, 0, M.MAV_SYS_STATUS_PREARM_CHECK, 0, 16000, 0,
                                        100 - sid % 30, 0, 0, 0, 0, 0, 0)
                self._send_position(mav, sid, t)
            self.clock.sleep_s(max(0.0, t + period - self.clock.now_s()))

    def start(self) -> MavlinkFleet:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.conn.close()
