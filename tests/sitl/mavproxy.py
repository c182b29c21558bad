"""MAVProxy as a test peer: run in its own venv (it pulls in opencv-python), driven on stdin."""

from __future__ import annotations

import os
import queue
import re
import subprocess
import threading
from pathlib import Path

import pytest

from companion.clock import WallClock

ROOT = Path(__file__).parents[2]


def mavproxy_executable() -> Path:
    path = Path(os.environ.get("CORRAL_MAVPROXY", ROOT / ".venv-mavproxy/bin/mavproxy.py"))
    if not path.exists():
        pytest.skip(f"MAVProxy not installed at {path} (`make test` installs it)")
    return path


class MavProxy:
    MODULES = "link,param,wp,mode,arm,cmdlong"

    def __init__(self, port: int, workdir: Path) -> None:
        workdir.mkdir(parents=True, exist_ok=True)
        exe = mavproxy_executable()
        self.proc = subprocess.Popen(
            [str(exe.parent / "python"), str(exe), f"--master=udpin:127.0.0.1:{port}",
             f"--default-modules={self.MODULES}"],
            cwd=workdir, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: queue.Queue[str] = queue.Queue()
        self.transcript: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()
        self.clock = WallClock()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 10.0) -> re.Match[str]:
        """Wait for an output line matching `pattern`; fail with the transcript if none."""
        regex = re.compile(pattern)
        end = self.clock.now_s() + timeout_s
        while (left := end - self.clock.now_s()) > 0:
            try:
                line = self.lines.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            self.transcript.append(line)
            if m := regex.search(line):
                return m
        raise AssertionError(f"MAVProxy never printed /{pattern}/:\n" + "\n".join(self.transcript))

    def poll(self, command: str, pattern: str, timeout_s: float = 10.0) -> re.Match[str]:
        """Send `command` once a second until its output matches (e.g. a value being set)."""
        end = self.clock.now_s() + timeout_s
        while True:
            self.send(command)
            try:
                return self.expect(pattern, min(1.0, max(0.1, end - self.clock.now_s())))
            except AssertionError:
                if self.clock.now_s() >= end:
                    raise

    def close(self) -> None:
        if self.proc.poll() is None:
            self.send("exit")
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
