"""`corral station serve`'s bad input: one line naming the problem, exit code 2, and
nothing left listening."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

from mission.station.web.cli import main
from tests.sitl.sim_process import free_udp_port


def run(capsys, *argv: str) -> tuple[int, str]:  # type: ignore[no-untyped-def]
    code = main(["--link", f"udpin:127.0.0.1:{free_udp_port()}", *argv])
    return code, capsys.readouterr().err.strip()


def test_off_loopback_without_a_token_is_refused(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.delenv("CORRAL_STATION_TOKEN", raising=False)
    code, err = run(capsys, "--host", "0.0.0.0", "--port", "0")
    assert code == 2
    assert err == ("corral station serve: bound to 0.0.0.0: give a token (--token-file FILE "
                   "or CORRAL_STATION_TOKEN); only 127.0.0.1 may run without one")


def test_bad_files_and_values_are_named(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    empty = tmp_path / "token"
    empty.write_text("\n")
    assert run(capsys, "--token-file", str(empty)) == (
        2, f"corral station serve: --token-file {empty}: empty")
    missing = tmp_path / "nope"
    code, err = run(capsys, "--token-file", str(missing))
    assert code == 2 and err.startswith(f"corral station serve: --token-file {missing}: ")
    assert run(capsys, "--reference", "30.6") == (
        2, "corral station serve: --reference '30.6': want LAT,LON")
    assert run(capsys, "--reference", "95,0") == (
        2, "corral station serve: --reference '95,0': not a position")


def test_a_busy_port_is_a_clear_error(capsys) -> None:  # type: ignore[no-untyped-def]
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        code, err = run(capsys, "--port", str(port))
    assert code == 2
    assert err.startswith(f"corral station serve: cannot listen on 127.0.0.1:{port}: ")
