"""The page with 50 boats: a MAVLink fleet of 50 (`harness.MavlinkFleet`, each boat's
position at 4 Hz) into `corral station serve`, and the page in Chromium counting what it
receives and how long it takes to draw (`window.corralStats`).

    PYTHONPATH=$PWD python -m tests.web.fifty --seconds 20

prints the figures (states a second, position updates a second per boat, the longest gap
between two pictures, milliseconds per redraw). The test (`test_fifty_boats.py`) runs a
short form and checks what the page shows against what the fleet sent."""

from __future__ import annotations

import argparse
import json
import statistics
from dataclasses import dataclass
from pathlib import Path

from companion.clock import WallClock
from sim.world import DEFAULT_ORIGIN
from tests.sitl.sim_process import free_udp_port
from tests.web.harness import ARTEFACTS, TOKEN, MavlinkFleet, ServeProcess, launch_browser

BOATS = 50


@dataclass
class Rig:
    fleet: MavlinkFleet
    serve: ServeProcess

    @classmethod
    def start(cls, workdir: Path, boats: int = BOATS) -> Rig:
        port = free_udp_port()
        serve = ServeProcess(port, workdir, "--reference",
                             f"{DEFAULT_ORIGIN[0]},{DEFAULT_ORIGIN[1]}").start()
        return cls(MavlinkFleet(port, boats, DEFAULT_ORIGIN).start(), serve)

    def stop(self) -> None:
        self.fleet.stop()
        self.serve.stop()


def open_page(browser, url: str, boats: int = BOATS):  # type: ignore[no-untyped-def]
    page = browser.new_page(viewport={"width": 1400, "height": 900}, bypass_csp=True)
    page.goto(url + f"#token={TOKEN}")
    page.wait_for_function(f"document.querySelectorAll('#boats tbody tr').length === {boats}"
                           " && window.corral.state.boats.every(b => b.en_m)", timeout=30000)
    return page


def measure(page, seconds: float, clock: WallClock | None = None) -> dict:  # type: ignore[no-untyped-def]
    """What the page received and drew over `seconds` of wall time."""
    clock = clock or WallClock()
    reset = ("Object.assign(window.corralStats, {states: 0, renders: 0, renderMsSum: 0, "
             "renderMsMax: 0, maxGapMs: 0, gapsOver500ms: 0, boatUpdates: {}, "
             "t0: performance.now()})")
    page.evaluate(reset)
    clock.sleep_s(seconds)
    s = page.evaluate("({...window.corralStats, t1: performance.now()})")
    span_s = (s["t1"] - s["t0"]) / 1000.0
    per_boat = [n / span_s for n in s["boatUpdates"].values()]
    return {"seconds": round(span_s, 2), "boats": len(per_boat),
            "states_per_s": round(s["states"] / span_s, 2),
            "boat_updates_per_s_min": round(min(per_boat), 2) if per_boat else 0.0,
            "boat_updates_per_s_median": round(statistics.median(per_boat), 2)
            if per_boat else 0.0,
            "max_gap_between_states_ms": round(s["maxGapMs"], 1),
            "gaps_over_500_ms": s["gapsOver500ms"],
            "redraws_per_s": round(s["renders"] / span_s, 2),
            "redraw_ms_mean": round(s["renderMsSum"] / max(1, s["renders"]), 2),
            "redraw_ms_max": round(s["renderMsMax"], 2)}


def cpu_s(pid: int) -> float:
    """A process's CPU time so far (user + system), from /proc."""
    import os

    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    rig = Rig.start(ARTEFACTS / "fifty")
    try:
        with sync_playwright() as p:
            browser = launch_browser(p)
            page = open_page(browser, rig.serve.url)
            assert rig.serve.proc is not None
            cpu0 = cpu_s(rig.serve.proc.pid)
            figures = measure(page, args.seconds)
            figures["server_cpu_share"] = round(
                (cpu_s(rig.serve.proc.pid) - cpu0) / figures["seconds"], 3)
            page.screenshot(path=str(ARTEFACTS / "fifty-boats.png"))
            browser.close()
    finally:
        rig.stop()
    print(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
