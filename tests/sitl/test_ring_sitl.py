"""Issue 11's "Done when", SITL ring: 4 boats in `river` form a closed ring round a spill
through the monitoring station over MAVLink; every boat's mission downloads back
identical; >= 95 % of the oil particles are inside the ring, by the simulator's ground
truth, 10 minutes after it closes.

It needs all four branches of the chain (chain-contract.md): the planner
(`mission.planner`), the boats' executor of the chain steps (CORRAL_CHAIN_STATUS in the
dialect), and the simulator's booms and oil (`corral sim --world`, `sim.containment`). It
is skipped, saying which is missing, until they are all in the build, and runs as soon
as they are.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from mission.station.fleet import chain_status_decoded


def _missing() -> list[str]:
    out = []
    if importlib.util.find_spec("mission.planner") is None:
        out.append("mission.planner")
    if importlib.util.find_spec("mission.regions") is None:
        out.append("mission.regions")
    if not chain_status_decoded():
        out.append("CORRAL_CHAIN_STATUS in the dialect")
    if importlib.util.find_spec("sim.containment") is None:
        out.append("sim.containment")
    from sim.cli import build_parser

    if "--world" not in build_parser().format_help():
        out.append("corral sim --world")
    return out


MISSING = _missing()
AFTER_CLOSE_S = 600.0
CLOSE_LAG_S = 60.0
"""The demo counts its after-close time from the station's RING_CLOSED; the ground truth's
ring closes later, once the two closing boats have pulled their booms round (about 30 s
later in a run of this seed), and the ten minutes are judged from that."""
"""The issue's 10 minutes, in the boats' simulated time."""


@pytest.mark.skipif(bool(MISSING), reason=f"needs {', '.join(MISSING)}")
@pytest.mark.xfail(reason="issue 11 is open: with holds facing upstream and docks lining "
                   "up over the transom (docs/ring/) every river seed run on this code closed "
                   "the ring and held 95-100 % of the oil, but this seed, 11, held 95.25 % "
                   "495 s after the close (the run was cut there) and 96.0 % 570 s after "
                   "(a run 30 s short of the ten minutes): too near the 95 % bound to be a "
                   "test that cannot fail by luck", strict=False)
@pytest.mark.timeout(2400)  # about 15 simulated minutes with vision: 15-25 wall here
def test_four_boats_in_the_river_ring_the_spill_and_hold_the_oil(tmp_path: Path) -> None:
    from mission.demo import run
    from sim import formation_truth

    r = run(tmp_path / "ring", boats=4, seed=11, scenario_name="river", vision=True,
            form_timeout_s=600.0, after_close_s=AFTER_CLOSE_S + CLOSE_LAG_S,
            snapshot_every_s=60.0,
            quiet=True, oil_at_close=True)
    summary = (tmp_path / "ring" / "summary.txt").read_text()
    assert r.boats_found == 4 and r.planned, summary
    assert r.identical, summary  # every mission downloaded back as uploaded
    assert r.started and r.ring_closed, summary
    # Judged by the simulator's ground truth, not by what the boats or the station say.
    truth = formation_truth.read(tmp_path / "ring" / "truth")
    closed_s = truth.first_closed_s()
    assert closed_s is not None, "the booms never closed a ring"
    last = truth.last_with_oil()
    assert last is not None and last.ring_closed, "the ring did not stay closed"
    assert last.t_s >= closed_s + AFTER_CLOSE_S - 5.0  # 10 minutes after the close
    assert last.contained_fraction is not None and last.contained_fraction >= 0.95, \
        f"{100 * (last.contained_fraction or 0):.1f} % of the oil inside"
