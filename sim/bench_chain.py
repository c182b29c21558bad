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


def run(runs: int = 1, fleets: tuple[int, ...] = FLEETS, timeout_s: float = 300.0,
        vision: bool = False) -> list[dict]:
    from mission.demo import run as demo_run

    rows = []
    for n in fleets:
        times, ok, missing, why = [], 0, [], ""
        for seed in range(runs):
            with tempfile.TemporaryDirectory(prefix=f"corral-formation-{n}-") as tmp:
                r = demo_run(Path(tmp), boats=n, seed=100 + seed, vision=vision,
                             form_timeout_s=timeout_s, after_close_s=0.0,
                             snapshot_every_s=1e9, quiet=True)
            missing = r.features.missing()
            if r.ring_closed:
                ok += 1
                if r.time_to_enclose_s is not None:
                    times.append(r.time_to_enclose_s)
            else:
                why = r.failure or (missing[0] if missing else "not closed")
        rows.append({"boats": n, "runs": runs, "closed": ok,
                     "time_to_enclose_s": statistics.median(times) if times else None,
                     "why_not": why, "missing": missing})
    print("| boats | runs | ring closed | success rate | time to enclose (median, sim s) |")
    print("|---|---|---|---|---|")
    for r in rows:
        t = "not formed" if r["time_to_enclose_s"] is None else f"{r['time_to_enclose_s']:.0f}"
        print(f"| {r['boats']} | {r['runs']} | {r['closed']} | "
              f"{100 * r['closed'] / r['runs']:.0f} % | {t} |")
    for r in rows:
        if r["closed"] < r["runs"]:
            print(f"N = {r['boats']}: {r['why_not']}")
    return rows
