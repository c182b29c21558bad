"""Start `corral sim` as a separate process on ports the test picks, as a user would."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
from pathlib import Path

from autopilot_bridge.link import free_loopback_port
from companion.clock import WallClock


def free_udp_port() -> int:
    return free_loopback_port(socket.SOCK_DGRAM)


def corral_command() -> list[str]:
    script = Path(sys.executable).with_name("corral")
    if script.exists():
        return [str(script)]
    found = shutil.which("corral")
    return [found] if found else [sys.executable, "-m", "companion.cli"]


class SimProcess:
    """`corral sim` sending to `udpout:127.0.0.1:PORT`; the GCS listens on PORT."""

    def __init__(self, state_dir: Path, port: int, boats: int = 1, speedup: float = 0.0,
                 seed: int = 1, tlog: Path | None = None,
                 gps_outages_per_h: float = 0.0) -> None:
        """No random GPS outages unless asked: at speed-up 0 the simulated hour a command
        lands in depends on the machine's load, and an outage then refuses the command."""
        self.args = [*corral_command(), "sim", "--boats", str(boats), "--gcs",
                     f"udpout:127.0.0.1:{port}", "--speedup", str(speedup), "--seed", str(seed),
                     "--state-dir", str(state_dir),
                     "--gps-outages-per-h", str(gps_outages_per_h)]
        if tlog is not None:
            self.args += ["--tlog", str(tlog)]
        self.log_path = state_dir.parent / f"{state_dir.name}-sim.log"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> SimProcess:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT)
        return self

    def stop(self) -> int:
        assert self.proc is not None
        self.proc.terminate()
        try:
            code = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self._log.close()
        return code

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def __enter__(self) -> SimProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if self.proc and self.proc.poll() is None:
            self.stop()


def wait_until(predicate, timeout_s: float, clock: WallClock | None = None) -> bool:  # type: ignore[no-untyped-def]
    clock = clock or WallClock()
    end = clock.now_s() + timeout_s
    while clock.now_s() < end:
        if predicate():
            return True
        clock.sleep_s(0.02)
    return bool(predicate())
