"""Same seed, same world: bit for bit, cameras and companion included."""

from __future__ import annotations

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
