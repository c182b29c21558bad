"""Same seed, same world: bit for bit, cameras and companion included."""

from __future__ import annotations

import json
from pathlib import Path

from autopilot_bridge.link import open_link
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl
from tests.sitl.sim_process import free_udp_port


def record(tmp: Path, seed: int) -> Path:
    out = tmp / f"run-{seed}-{len(list(tmp.iterdir()))}"
    sitl = Sitl(3, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=seed, speedup=0.0,
                scenario=SCENARIOS["choppy"], record_dir=out)
    for b in sitl.boats:  # drive them about: the thrusters matter to the trajectory
        b.autopilot.arm(force=True)
    sitl.run(5.0)
    sitl.close()
    return out


def test_same_seed_gives_identical_truth_and_frames(tmp_path: Path) -> None:
    a, b, c = record(tmp_path, 5), record(tmp_path, 5), record(tmp_path, 6)
    assert (a / "truth.jsonl").read_bytes() == (b / "truth.jsonl").read_bytes()
    assert (a / "truth.jsonl").read_bytes() != (c / "truth.jsonl").read_bytes()
    for name in ("boat-1/000010.png", "boat-3/000049.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes()


def record_formation(tmp: Path, seed: int) -> Path:
    from sim.bench_formation import ring_world

    out = tmp / f"world-{seed}-{len(list(tmp.iterdir()))}"
    sitl = Sitl(4, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=seed, speedup=0.0,
                scenario=SCENARIOS["river"], record_dir=out,
                world_file=ring_world(4, 10.0, 100))
    assert sitl.formation is not None
    sitl.formation.latch(1, 0)  # a boom paying out as the current works on it
    sitl.formation.latch(2, 1, deployed=True)
    for b in sitl.boats:
        b.autopilot.arm(force=True)
    sitl.run(6.0)
    sitl.close()
    return out


def test_same_seed_and_world_file_give_identical_booms_and_oil(tmp_path: Path) -> None:
    a, b, c = (record_formation(tmp_path, s) for s in (5, 5, 6))
    for name in ("truth.jsonl", "formation.jsonl"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (a / "formation.jsonl").read_bytes() != (c / "formation.jsonl").read_bytes()
    lines = [json.loads(line) for line in (a / "formation.jsonl").read_text().splitlines()]
    oil = [line for line in lines if "oil_en_m" in line]
    assert len(oil[0]["oil_en_m"]) == 100 and [line["t"] for line in oil] == [5.0]
    assert [len(line["booms"]) for line in lines if "booms" in line] == [2] * 6
