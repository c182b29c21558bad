"""`corral station plan|deploy|watch`, run as a user runs them."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import pytest

from tests.sitl.sim_process import SimProcess, free_udp_port
from tests.test_cli import corral

HAS_PLANNER = importlib.util.find_spec("mission.planner") is not None
CIRCLE = "30.6193,-96.3389,0.8"  # 4 booms of 10 m ring at most 1 m, 3 m clear of it
BOATS = "1:30.6190,-96.3390;2:30.6190,-96.33894;3:30.6190,-96.33888;4:30.6190,-96.33882"


@pytest.mark.skipif(HAS_PLANNER, reason="the planner is in this build")
def test_plan_without_the_planner_says_so(tmp_path: Path) -> None:
    r = corral("station", "plan", "--circle", CIRCLE, "--boats", BOATS, "--boom-length", "10",
               "--out", str(tmp_path / "p"))
    assert r.returncode == 2 and "no planner" in r.stderr
    assert not (tmp_path / "p").exists()


@pytest.mark.skipif(not HAS_PLANNER, reason="needs mission.planner (branch h/planner)")
def test_plan_writes_one_mission_per_boat_and_the_map(tmp_path: Path) -> None:
    out = tmp_path / "p"
    r = corral("station", "plan", "--circle", CIRCLE, "--boats", BOATS, "--boom-length", "10",
               "--out", str(out))
    assert r.returncode == 0, r.stderr
    plan = json.loads((out / "plan.json").read_text())
    assert sorted(plan["order"]) == [1, 2, 3, 4] and sorted(plan["missions"]) == list("1234")
    for sid in range(1, 5):
        doc = json.loads((out / f"boat-{sid}.plan").read_text())
        assert doc["fileType"] == "Plan" and doc["mission"]["items"]
    assert cv2.imread(str(out / "plan.png")) is not None


@pytest.mark.parametrize("args, words", [
    (["plan", "--circle", "1,2", "--boats", BOATS, "--boom-length", "10", "--out", "x"],
     "--circle '1,2': want LAT,LON,RADIUS_M"),
    (["plan", "--circle", CIRCLE, "--boats", "1:30.6", "--boom-length", "10", "--out", "x"],
     "--boats '1:30.6': want ID:LAT,LON"),
    (["deploy", "--plan", "no/such/dir"], "no/such/dir: [Errno 2] No such file"),
])
def test_bad_input_is_one_clear_line(args: list[str], words: str, tmp_path: Path) -> None:
    r = corral("station", *args)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_plan_file_that_is_not_a_plan_names_itself(tmp_path: Path) -> None:
    (tmp_path / "plan.json").write_text(json.dumps({"order": [1]}))
    r = corral("station", "deploy", "--plan", str(tmp_path))
    assert r.returncode == 2 and "plan.json: not a station plan" in r.stderr


def test_watch_lists_the_boats_it_hears_and_draws_them(tmp_path: Path) -> None:
    port = free_udp_port()
    with SimProcess(tmp_path / "state", port, boats=2, speedup=1.0):
        r = corral("station", "watch", "--plain", "--duration", "6", "--link",
                   f"udpin:127.0.0.1:{port}", "--map", str(tmp_path / "m.png"))
    assert r.returncode == 0, r.stderr
    assert "boat 1 discovered" in r.stdout and "boat 2 discovered" in r.stdout
    assert "2 boat(s) heard" in r.stdout
    assert cv2.imread(str(tmp_path / "m.png")) is not None


def test_deploy_uploads_checks_arms_and_starts_a_plan_directory(tmp_path: Path) -> None:
    from mission.station.planning import write_plan_dir
    from tests.station.test_deploy_sitl import hand_plan

    plan = hand_plan()
    for sid in (3,):  # two boats are enough here
        del plan.missions[sid], plan.stations[sid]
    plan.order = [1, 2]
    write_plan_dir(tmp_path / "plan", plan)
    port = free_udp_port()
    with SimProcess(tmp_path / "state", port, boats=2, speedup=4.0) as sim:
        r = corral("station", "deploy", "--plan", str(tmp_path / "plan"), "--plain",
                   "--follow-s", "5", "--link", f"udpin:127.0.0.1:{port}", timeout=240)
    out = r.stdout
    assert "boat 1: mission downloads back identical" in out, out + sim.log()[-2000:]
    assert "boat 2: mission downloads back identical" in out
    assert "boat 1: arm ACCEPTED" in out and "boat 2: AUTO (mission start) ACCEPTED" in out
    assert "CHAIN FORMATION START" in out
    # This plan has no ring to close: the deploy ends without one, and says why.
    assert r.returncode == 1
    assert "ring NOT closed" in r.stderr or "did not take the formation start" in r.stderr
