"""`corral sim --record`: what a recording holds, and what it costs."""

from __future__ import annotations

from pathlib import Path

from autopilot_bridge.link import open_link
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl
from tests.sitl.sim_process import free_udp_port


def test_a_truth_only_recording_renders_no_camera_and_writes_no_frame(tmp_path: Path) -> None:
    """The bench's chain runs need the ground truth, not 10 frames a second of every boat."""
    out = tmp_path / "rec"
    sitl = Sitl(2, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], speedup=0.0,
                scenario=SCENARIOS["river"], record_dir=out, record_frames=False)
    sitl.run(2.0)
    sitl.close()
    assert sitl.frames_rendered == 0
    assert not list(out.glob("boat-*"))
    assert len((out / "truth.jsonl").read_text().splitlines()) >= 19  # every 0.1 s
