"""`corral bench --chain`: time to enclose and success rate of the chain formation for
N = 4, 8 and 16 boats, each a short seeded run of `corral demo`'s whole path (the sim as a
process, the station over MAVLink, the ring judged by the boats' reports).

A run succeeds when the ring closes; its time to enclose is the boats' simulated time from
the chain start to the close. Runs are short and seeded; until every part of the chain is in
the build, a cell reports "not formed" and what is missing.

(`--chain`, not `--formation`: simboom's `corral bench --formation` is the simulator's
real-time factor with booms and oil, `sim.bench_formation`.)
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

FLEETS = (4, 8, 16)
FORM_TIMEOUT_MIN_S = 300.0
FORM_TIMEOUT_PER_BOAT_S = 60.0
"""Wall seconds allowed per boat, for the boats to reach their stations and again for the
chain to close (the demo's `form_timeout_s`). The docks run one after another, one per
boat: a 16-boat ring (seed 100) closed 856 simulated s after its start, 53 s a dock, in
244 s of wall time on this 2-core machine, 15 s a dock (the sim 3.5x faster than real
time without cameras). 60 s a boat is four times that, room for the machine's load without
keeping a stuck run alive long; a fixed 300 s left the 16-boat run 25 % over its 244 s
on a quiet machine, and cuts it off under any load that slows the sim by more. Never under
the 300 s a 4-boat run always had."""


def form_timeout_s(boats: int) -> float:
    """The demo's wall-clock timeout for a fleet of `boats` (s): FORM_TIMEOUT_PER_BOAT_S a
    boat, at least FORM_TIMEOUT_MIN_S."""
    return max(FORM_TIMEOUT_MIN_S, FORM_TIMEOUT_PER_BOAT_S * boats)


def run(runs: int = 1, fleets: tuple[int, ...] = FLEETS, timeout_s: float | None = None,
        vision: bool = False) -> list[dict]:
    """`runs` seeded runs (seeds 100, 101, ...) per fleet size; `timeout_s` (wall s)
    overrides `form_timeout_s`."""
    from mission.demo import run as demo_run

    rows = []
    for n in fleets:
        times, walls, ok, missing, why = [], [], 0, [], []
        for seed in range(runs):
            with tempfile.TemporaryDirectory(prefix=f"corral-formation-{n}-") as tmp:
                r = demo_run(Path(tmp), boats=n, seed=100 + seed, vision=vision,
                             form_timeout_s=form_timeout_s(n) if timeout_s is None
                             else timeout_s, after_close_s=0.0,
                             snapshot_every_s=1e9, quiet=True)
            missing = r.features.missing()
            walls.append(r.wall_s)
            if r.ring_closed:
                ok += 1
                if r.time_to_enclose_s is not None:
                    times.append(r.time_to_enclose_s)
            else:
                why.append(f"seed {100 + seed}: "
                           + (r.failure or (missing[0] if missing else "not closed")))
        rows.append({"boats": n, "runs": runs, "closed": ok,
                     "time_to_enclose_s": statistics.median(times) if times else None,
                     "times_s": times, "wall_s": statistics.median(walls),
                     "why_not": why, "missing": missing})
    print("| boats | runs | ring closed | success rate | time to enclose (median, sim s) "
          "| wall time per run (median, s) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        t = "not formed" if r["time_to_enclose_s"] is None else f"{r['time_to_enclose_s']:.0f}"
        print(f"| {r['boats']} | {r['runs']} | {r['closed']} | "
              f"{100 * r['closed'] / r['runs']:.0f} % | {t} | {r['wall_s']:.0f} |")
    for r in rows:
        for why in r["why_not"]:
            print(f"N = {r['boats']}, {why}")
    return rows
