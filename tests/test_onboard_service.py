"""`corral run` as the onboard service: its config checked, the boards of another process
flown over CAN, the systemd notify protocol spoken, and SIGTERM leaving the thrusters
stopped and the logs on disk."""

from __future__ import annotations

import os
import socket
import subprocess
import threading
from pathlib import Path

import can
import dronecan
import pytest
from pymavlink import mavutil

from companion import service
from companion.can.transfers import Reassembler
from companion.clock import WallClock
from tests.sitl.sim_process import corral_command, free_udp_port

REPO = Path(__file__).resolve().parents[1]
RAW_COMMAND = dronecan.uavcan.equipment.esc.RawCommand
COMPANION_NODE = 10


def corral(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*corral_command(), *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def test_check_passes_on_the_example_config() -> None:
    result = corral("run", "--config", "examples/corral.toml", "--check")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "ok: CAN bus udp_multicast:239.74.163.2: open" in result.stdout
    assert "passed" in result.stdout


def test_check_names_the_key_of_every_problem(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "boat.toml"
    config.write_text('[boards]\nkind = "can"\ncan_interface = "socketcan"\n'
                      'can_channel = "can9"\n'
                      '[camera]\ndevice = "/dev/corral-no-camera"\n'
                      '[links]\nurls = ["serial:/dev/corral-no-radio:57600"]\n'
                      f'signing_key = "{tmp_path / "absent.key"}"\n'
                      f'[state]\ndir = "{tmp_path / "state"}"\n')
    assert service.main(["--config", str(config), "--check"]) == 2
    out, err = capsys.readouterr()
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(errors) == 4, err
    for key in ("boards.can_channel", "camera.device", "links.urls[0]", "links.signing_key"):
        assert any(key in line for line in errors), (key, errors)
    assert "ok: state.dir" in out  # what is fine is said too


@pytest.mark.parametrize(("table", "says"), [
    ('[boards]\nkind = "can"\ncan_interface = "pcan"\n',
     "boards.can_interface = 'pcan': expected one of socketcan, slcan, gs_usb"),
    ('[boards]\nkind = "can"\ncan_bitrate = 5\n', "boards.can_bitrate = 5"),
    ('[log]\ndir = 5\n', "log.dir (where the tlog"),
    ('[links]\nsigning_key = "/nonexistent/key"\n', "links.signing_key = '/nonexistent/key'"),
])
def test_start_refuses_a_config_naming_the_key(tmp_path: Path, table: str, says: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "boat.toml"
    config.write_text(table)
    assert service.main(["--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert says in err, err


class CommandTap:
    """Every RawCommand our companion puts on the bus, read as it comes (a thread, so the
    socket's buffer never fills with the boards' traffic and drops the last word)."""

    def __init__(self, group: str) -> None:
        self.bus = can.Bus(interface="udp_multicast", channel=group)
        self.commands: list[list[int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assembler = Reassembler()
        while not self._stop.is_set():
            msg = self.bus.recv(0.1)
            if msg is None or msg.arbitration_id & 0x7F != COMPANION_NODE \
                    or msg.arbitration_id & 0x80:
                continue
            t = assembler.feed(msg, 0.0)
            if t is not None and t.data_type_id == RAW_COMMAND.default_dtid:
                self.commands.append([int(c) for c in t.payload.cmd])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.bus.shutdown()


def drain(notify: socket.socket) -> list[str]:
    states = []
    while True:
        try:
            states.append(notify.recv(256).decode())
        except TimeoutError:
            return states


def test_flies_boards_in_another_process_and_stops_them_on_sigterm(tmp_path: Path) -> None:
    port = free_udp_port()
    group = f"239.74.163.{3 + port % 250}"
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp_path / "notify.sock"))
    notify.settimeout(0.2)
    config = tmp_path / "boat.toml"
    config.write_text(f'[boards]\nkind = "can"\ncan_interface = "udp_multicast"\n'
                      f'can_channel = "{group}"\n'
                      f'[links]\nurls = ["udpout:127.0.0.1:{port}"]\n'
                      f'[state]\ndir = "{tmp_path / "state"}"\n'
                      f'[log]\ndir = "{tmp_path / "logs"}"\n')
    env = {**os.environ, "NOTIFY_SOCKET": str(tmp_path / "notify.sock"),
           "WATCHDOG_USEC": "1000000"}
    boards = subprocess.Popen([*corral_command(), "sim", "--boards-on", f"udp_multicast:{group}"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    tap = CommandTap(group)
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="all")
    run = subprocess.Popen([*corral_command(), "run", "--config", str(config)], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        pos = gcs.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=40)
        assert pos is not None  # a fix from the other process's GNSS board, over CAN
        assert abs(pos.lat / 1e7 - 30.6190) < 1e-3
        gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_MOTOR_TEST, 0, 0,
                                  mavutil.mavlink.MOTOR_TEST_THROTTLE_PERCENT, 30, 60, 0, 0, 0)
        ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        WallClock().sleep_s(0.5)
        assert [2457, 2457] in tap.commands  # 30 % of 8191, both thrusters
        states = drain(notify)
        assert "READY=1" in states and "WATCHDOG=1" in states
    finally:
        run.terminate()
        out, _ = run.communicate(timeout=20)
        boards.terminate()
        boards.wait(timeout=10)
        gcs.close()
    assert run.returncode == 0, out
    WallClock().sleep_s(0.3)
    tap.close()
    assert tap.commands[-1] == [0, 0]  # its last word on the bus: stop
    assert drain(notify)[-1] == "STOPPING=1"
    notify.close()
    logs = sorted(p.name for p in (tmp_path / "logs").iterdir())
    assert {"corral-1.tlog", "corral-1.can.log", "corral.log"} <= set(logs)
    assert (tmp_path / "logs" / "corral-1.tlog").stat().st_size > 1000  # flushed
    assert len(list(can.LogReader(tmp_path / "logs" / "corral-1.can.log"))) > 100
