"""The `corral` command line, run as a user runs it."""

from __future__ import annotations

import os
import re
import signal
import subprocess
from pathlib import Path

import pytest

from params.catalog import all_params
from tests.sitl.sim_process import corral_command


def corral(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*corral_command(), *args], capture_output=True, text=True,
                          timeout=timeout)


def test_params_prints_the_reference_as_markdown() -> None:
    result = corral("params")
    assert result.returncode == 0
    rows = [line for line in result.stdout.splitlines() if line.startswith("| `")]
    assert len(rows) == len(all_params())


def test_unknown_subcommand_is_an_error() -> None:
    result = corral("fly-to-the-moon")
    assert result.returncode == 2 and "invalid choice" in result.stderr


def test_run_refuses_boards_it_does_not_have(tmp_path: Path) -> None:
    """No CAN adapter on this machine: a start is refused naming the keys (systemd
    restarts the service until the adapter is there)."""
    config = tmp_path / "boat.toml"
    config.write_text('[boards]\nkind = "can"\ncan_channel = "can0"\n')
    result = corral("run", "--config", str(config))
    assert result.returncode == 2, result.stderr
    assert "boards.can_interface, boards.can_channel = 'socketcan', 'can0'" in result.stderr


def test_run_names_the_bad_line_of_its_config(tmp_path: Path) -> None:
    config = tmp_path / "boat.toml"
    config.write_text('[boards]\nkind = "sim"\nlinks = [oops\n')
    result = corral("run", "--config", str(config))
    assert result.returncode == 2 and "line 3" in result.stderr


def test_bench_prints_every_row_with_figures() -> None:
    result = corral("bench", "--reps", "2", "--sim-seconds", "10", timeout=300)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert re.search(r"sim real-time factor, 1 boat.*\| [\d.]+× \|", out)
    for boats in ("1 boat", "4 boats", "16 boats"):
        assert re.search(rf"{boats}, cameras at 10 Hz, river \| [\d.]+× \|", out), out
    assert re.search(r"camera frame render, 640×480.*\| [\d.]+ \|", out)
    for row in ("mission upload, 100 items", "mission download, 100 items",
                "full parameter download"):
        assert re.search(re.escape(row) + r".*\| [\d.]+ \| [\d.]+ \| [\d.]+× \|", out), out


def test_bench_transfers_alone_take_turns_and_show_the_mission_write() -> None:
    result = corral("bench", "--transfers", "--reps", "2", "--rounds", "2", timeout=300)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "real-time factor" not in out and "frame render" not in out
    for row in ("mission upload, 100 items", "mission download, 100 items",
                "full parameter download"):
        assert re.search(re.escape(row) + r".*\| [\d.]+ \| [\d.]+ \| [\d.]+× \|", out), out
    assert re.search(r"durable mission write, 100 items.*\| [\d.]+ \|", out), out


def test_demo_runs_the_formation_as_far_as_the_build_goes_and_says_so(tmp_path: Path) -> None:
    """A CI-sized demo: two boats, no cameras, a minute to form. The full-sized ring is
    tests/sitl/test_ring_sitl.py."""
    import json

    out = tmp_path / "report"
    result = corral("demo", "--boats", "2", "--no-vision", "--timeout", "60", "--after-close",
                    "10", "--out", str(out), timeout=600)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["boats_found"] == 2, result.stdout + result.stderr
    assert "--- summary" in result.stdout and "oil contained" in result.stdout
    if summary["not_available"]:  # degraded: each missing part said, one line each
        assert result.returncode == 0, result.stdout + result.stderr
        for missing in summary["not_available"]:
            assert missing in result.stdout
    else:  # everything is there: the station deployed it, and the exit says if it closed
        assert summary["missions_identical"] and summary["started"], summary
        assert result.returncode == 0  # it ran; whether the ring closed is the summary's
        assert ("ring: CLOSED" in result.stdout) == bool(summary["ring_closed"])
    assert (out / "tlogs" / "sim.tlog").stat().st_size > 0
    assert list((out / "maps").glob("*.png")) and (out / "trajectories.png").exists()
    assert not list((out / "truth").glob("boat-*/*.png"))  # no vision: no camera frames


def test_sim_runs_the_river_with_four_boats_and_records_frames_and_truth(tmp_path: Path) -> None:
    import json

    import cv2

    from tests.sitl.sim_process import free_udp_port

    record = tmp_path / "rec"
    result = corral("sim", "--scenario", "river", "--boats", "4", "--speedup", "0",
                    "--duration", "5", "--seed", "3", "--record", str(record), "--state-dir",
                    str(tmp_path / "state"), "--gcs", f"udpout:127.0.0.1:{free_udp_port()}")
    assert result.returncode == 0, result.stderr
    meta = json.loads((record / "meta.json").read_text())
    assert meta["scenario"] == "river" and meta["boats"] == 4
    truth = [json.loads(line) for line in (record / "truth.jsonl").read_text().splitlines()]
    assert len(truth) == 50 and len(truth[0]["boats"]) == 4
    assert abs(truth[-1]["current_en_m_s"][0]) > 0.1  # the river flows
    frames = [json.loads(line) for line in (record / "frames.jsonl").read_text().splitlines()]
    assert len(frames) == 4 * 50
    image = cv2.imread(str(record / frames[-1]["file"]))
    assert image.shape == (480, 640, 3)


def test_sim_names_the_bad_line_of_a_parameter_file_and_keeps_it_aside(tmp_path: Path) -> None:
    """A corrupt state file must not ground the boat: defaults, loudly, the file kept."""
    from tests.sitl.sim_process import free_udp_port

    state = tmp_path / "state"
    (state / "boat-1").mkdir(parents=True)
    (state / "boat-1" / "params.parm").write_text("WP_RADIUS 2.5\nWP_SPEED fast\n")
    result = corral("sim", "--state-dir", str(state), "--gcs",
                    f"udpout:127.0.0.1:{free_udp_port()}", "--duration", "1", "--speedup", "0")
    assert result.returncode == 0, result.stderr
    assert "params.parm:2: 'fast' is not a number" in result.stderr
    assert (state / "boat-1" / "params.parm.bad-1").read_text() == "WP_RADIUS 2.5\nWP_SPEED fast\n"


@pytest.mark.parametrize(("args", "says"), [
    (["--speedup", "nan"], "--speedup: 'nan' is not a finite number"),
    (["--speedup", "inf"], "--speedup: 'inf' is not a finite number"),
    (["--speedup", "-1"], "--speedup: -1 must be >= 0"),
    (["--seed", "-1"], "--seed: -1 is outside 0.."),
    (["--seed", "1.5"], "--seed: '1.5' is not a whole number"),
    (["--boats", "1000"], "--boats: 1000 is outside 1..254"),
    (["--boats", "0"], "--boats: 0 is outside 1..254"),
    (["--duration", "0"], "--duration: 0 must be > 0"),
    (["--duration", "-3"], "--duration: -3 must be > 0"),
    (["--duration", "nan"], "--duration: 'nan' is not a finite number"),
])
def test_sim_refuses_bad_numbers_on_the_command_line_in_one_line(
        tmp_path: Path, args: list[str], says: str) -> None:
    state = tmp_path / "state"
    result = corral("sim", "--state-dir", str(state), *args)
    assert result.returncode == 2 and says in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    assert not state.exists()  # refused before anything is written


def test_sim_names_a_tlog_or_record_path_it_cannot_write(tmp_path: Path) -> None:
    from tests.sitl.sim_process import free_udp_port

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for args in (["--tlog", str(tmp_path)], ["--tlog", str(blocker / "x.tlog")],
                 ["--record", str(blocker / "rec")]):
        result = corral("sim", "--state-dir", str(tmp_path / "state"), "--duration", "1",
                        "--gcs", f"udpout:127.0.0.1:{free_udp_port()}", *args)
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr and str(tmp_path) in result.stderr


@pytest.mark.parametrize(("config", "says"), [
    ('[link]\nurls = ["udpin:0.0.0.0:14550"]\n', "unknown table [link]"),
    ('[links]\nurl = ["udpin:0.0.0.0:14550"]\n', "unknown key links.url"),
    ('[links]\nurls = "udpin:0.0.0.0:14550"\n', "links.urls (MAVLink connection strings) "
                                                 "must be a list, not str"),
    ('[links]\nurls = [5]\n', "links.urls must be a list of strings"),
    ('[state]\ndir = 3\n', "state.dir (where parameters and missions are kept) must be a str"),
    ('boards = "sim"\n', "boards must be a table"),
    ('[boards]\nkind = "usb"\n', "boards.kind = 'usb': expected one of 'sim', 'can'"),
])
def test_run_refuses_a_config_it_does_not_understand(tmp_path: Path, config: str,
                                                     says: str) -> None:
    path = tmp_path / "boat.toml"
    path.write_text(config)
    result = corral("run", "--config", str(path))
    assert result.returncode == 2 and says in result.stderr, result.stderr


def test_run_names_the_line_of_a_config_that_is_not_text(tmp_path: Path) -> None:
    path = tmp_path / "boat.toml"
    path.write_bytes(b'[boards]\nkind = "sim"\n\x89PNG\x00\xff\n')
    result = corral("run", "--config", str(path))
    assert result.returncode == 2 and f"{path}:3: not UTF-8 text" in result.stderr


def test_run_flies_the_configured_boat_with_its_stored_system_id(tmp_path: Path) -> None:
    """`corral run` keeps SYSID_THISMAV as the GCS set it, and answers on its link."""
    from pymavlink import mavutil

    from params import ParamStore
    from params.catalog import all_params
    from tests.sitl.sim_process import free_udp_port

    state = tmp_path / "boat"
    state.mkdir()
    ParamStore(all_params(), state / "params.parm").set("SYSID_THISMAV", 7)
    port = free_udp_port()
    config = tmp_path / "boat.toml"
    config.write_text(f'[links]\nurls = ["udpout:127.0.0.1:{port}"]\n'
                      f'[state]\ndir = "{state}"\n')
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="all")
    proc = subprocess.Popen([*corral_command(), "run", "--config", str(config)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
        assert hb is not None and hb.get_srcSystem() == 7
        assert hb.type == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
        pos = gcs.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=30)
        assert pos is not None and pos.get_srcSystem() == 7
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=15)
        gcs.close()
    assert proc.returncode == 0, out
    assert "system id 7" in out


def test_run_names_a_signing_key_file_it_cannot_use(tmp_path: Path) -> None:
    key = tmp_path / "boat.key"
    key.write_text("not a key\n")
    config = tmp_path / "boat.toml"
    from tests.sitl.sim_process import free_udp_port

    url = f"udpout:127.0.0.1:{free_udp_port()}"
    config.write_text(f'[links]\nurls = ["{url}"]\nsigning_key = "{key}"\n'
                      f'[state]\ndir = "{tmp_path / "s"}"\n')
    result = corral("run", "--config", str(config))
    assert result.returncode == 2
    assert f"{key}: expected 64 hex digits" in result.stderr


def test_run_signs_with_the_configured_key_file(tmp_path: Path) -> None:
    import hashlib

    from pymavlink import mavutil

    from tests.sitl.sim_process import free_udp_port

    key = tmp_path / "boat.key"
    key.write_text("passphrase: spill response\n")
    port = free_udp_port()
    config = tmp_path / "boat.toml"
    config.write_text(f'[links]\nurls = ["udpout:127.0.0.1:{port}"]\nsigning_key = "{key}"\n'
                      f'[state]\ndir = "{tmp_path / "s"}"\n')
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="all")
    proc = subprocess.Popen([*corral_command(), "run", "--config", str(config)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
        assert hb is not None  # read without a key; mavutil has now switched to MAVLink 2
        gcs.setup_signing(hashlib.sha256(b"spill response").digest(), sign_outgoing=True)
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and hb.get_signed()  # checked against the key by pymavlink
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=15)
        gcs.close()
    assert proc.returncode == 0, out
    assert not (tmp_path / "s" / "signing.key").exists()  # the configured file, not the store


def test_sim_names_a_signing_key_file_it_cannot_use(tmp_path: Path) -> None:
    key = tmp_path / "fleet.key"
    key.write_text("0123\n")
    result = corral("sim", "--signing-key", str(key), "--state-dir", str(tmp_path / "s"),
                    "--duration", "1")
    assert result.returncode == 2
    assert result.stderr.strip() == (f"corral sim: {key}: expected 64 hex digits (a 32-byte "
                                     "key) or 'passphrase: TEXT'")


def test_bench_soak_prints_its_table() -> None:
    result = corral("bench", "--soak", "--soak-hours", "0.02", "--soak-boats", "1")
    assert result.returncode == 0, result.stderr
    assert "soak: 1 boats, 0.02 simulated h" in result.stdout
    assert re.search(r"\| resident memory \(MB\) \| [\d.]+ \| [\d.]+ \|", result.stdout)
    assert re.search(r"\| 1 \| \d+ \| [\d.]+ \| [\d.]+ \|", result.stdout)  # heartbeats


def processes_mentioning(text: str) -> list[int]:
    """Pids of the live processes whose command line contains `text` (Linux /proc)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue  # gone meanwhile, or not ours to read
        if text in cmdline:
            pids.append(int(entry.name))
    return pids


def test_demo_web_shows_the_same_scenario_in_the_station_page(tmp_path: Path) -> None:
    """`corral demo --web`: the station's page serves the demo's boats and its plan while
    it runs (read over HTTP as the page reads it; the browser tests drive the page)."""
    import json
    import time
    import urllib.request

    proc = subprocess.Popen([*corral_command(), "demo", "--boats", "2", "--no-vision", "--web",
                             "--speedup", "1", "--timeout", "60", "--after-close", "5",
                             "--out", str(tmp_path / "report")],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            if "watch it at " in line:
                url = line.split("watch it at ", 1)[1].strip().split("#", 1)[0]
                break
        assert url is not None and url.startswith("http://127.0.0.1:")
        state: dict = {}
        for _ in range(120):
            with urllib.request.urlopen(url + "api/state", timeout=5) as r:
                state = json.loads(r.read())
            if len(state.get("boats", [])) == 2 and state.get("plan"):
                break
            time.sleep(0.5)  # noqa: TID251 - waiting on another process, not timing it
        assert sorted(b["system_id"] for b in state["boats"]) == [1, 2], state.get("boats")
        assert state["plan"] is not None
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    # Terminated, the demo stopped the simulator it had started (it once ran on, orphaned).
    left = processes_mentioning(str(tmp_path))
    for pid in left:  # do not leave them to the rest of the run
        os.kill(pid, signal.SIGKILL)
    assert left == []
