"""Issue 14's "draw a spill, plan, deploy, and watch the ring close", in Chromium, against
`corral sim --world` (4 boats round a spill, booms and oil, `--vision`) with the
station's page showing the simulator's ground truth (`--truth-dir`).

It needs the chain executor in the vehicles and the simulator's booms; in a build
without them it is skipped, naming what is missing (checked by feature, not by branch)."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

from playwright.sync_api import expect

from companion.geo import LocalFrame
from mission.station.fleet import chain_status_decoded
from sim.world import DEFAULT_ORIGIN
from tests.sitl.sim_process import SimProcess, free_udp_port
from tests.web.harness import TOKEN, ServeProcess

BOOM_M = 10.0
SPILL_R_M = 1.2  # inside largest_circle_radius_m(4, 10 m) = 1.58 m, the closing reach
START_R_M = 7.0
RING_TIMEOUT_MS = 900_000


def missing_features() -> list[str]:
    missing = []
    if not chain_status_decoded():
        missing.append("the chain executor (CORRAL_CHAIN_STATUS in the dialect)")
    from sim.cli import build_parser

    flags = {o for a in build_parser()._actions for o in a.option_strings}
    if "--world" not in flags:
        missing.append("the simulator's booms and oil (corral sim --world)")
    return missing


def world(frame: LocalFrame) -> dict:
    """4 boats 7 m round a 1.2 m spill at the origin, bows pointing at it (docs/world-file.md)."""
    boats = []
    for k in range(4):
        a = math.pi / 2 * k
        lat, lon = frame.to_lat_lon(START_R_M * math.cos(a), START_R_M * math.sin(a))
        boats.append({"lat_deg": lat, "lon_deg": lon,
                      "heading_deg": (math.degrees(a) + 180.0) % 360.0})
    return {"origin": {"lat_deg": DEFAULT_ORIGIN[0], "lon_deg": DEFAULT_ORIGIN[1]},
            "boom_length_m": BOOM_M, "boats": boats,
            "spill": {"circle": {"lat_deg": DEFAULT_ORIGIN[0], "lon_deg": DEFAULT_ORIGIN[1],
                                 "radius_m": SPILL_R_M}, "particles": 200}}


MISSING = missing_features()


@pytest.mark.skipif(bool(MISSING), reason="the ring cannot close in this build: missing "
                    + "; ".join(MISSING))
@pytest.mark.xfail(reason="issue 11 is open: the ring closes on every river seed tried "
                   "since the holds face upstream (docs/ring/), but not on enough runs to "
                   "call it certain; the page's part of it (draw, plan, upload, arm, AUTO, "
                   "start, watch) is what this drives", strict=False)
@pytest.mark.timeout(1800)  # on station, then the chain: minutes of simulated water
def test_draw_plan_deploy_and_watch_the_ring_close(browser, artefacts, tmp_path) -> None:  # type: ignore[no-untyped-def]
    frame = LocalFrame(*DEFAULT_ORIGIN)
    (tmp_path / "world.json").write_text(json.dumps(world(frame)))
    port = free_udp_port()
    state_dir, record = tmp_path / "state", tmp_path / "truth"
    sim = SimProcess(state_dir, port, boats=4, speedup=1.0)
    sim.args += ["--world", str(tmp_path / "world.json"), "--record", str(record), "--vision",
                 "--vision-on-demand", "--gps", "rtk"]
    sim.start()
    serve = ServeProcess(port, artefacts / "serve-ring", "--frames-dir", str(state_dir),
                         "--truth-dir", str(record),
                         "--reference", f"{DEFAULT_ORIGIN[0]},{DEFAULT_ORIGIN[1]}")
    try:
        serve.start()
        page = browser.new_page(viewport={"width": 1400, "height": 860}, bypass_csp=True)
        page.goto(serve.url + f"#token={TOKEN}")
        page.wait_for_function("window.corral.authed && window.corral.state.boats.length "
                               "=== 4 && window.corral.state.boats.every(b => b.ready)",
                               timeout=60000)
        page.locator("#btn-fit").click()
        page.locator("[data-tool=circle]").click()
        box = page.locator("#map").bounding_box()
        v = page.evaluate("({...window.corral.view})")
        x0 = box["x"] + box["width"] / 2 - v["e"] * v["pxPerM"]
        y0 = box["y"] + box["height"] / 2 + v["n"] * v["pxPerM"]
        page.mouse.move(x0, y0)
        page.mouse.down()
        page.mouse.move(x0 + SPILL_R_M * v["pxPerM"], y0, steps=4)
        page.mouse.up()
        page.fill("#boom", str(BOOM_M))
        page.locator("#btn-plan").click()
        page.wait_for_function("window.corral.state.plan !== null", timeout=20000)
        for button in ("upload", "arm", "auto"):
            page.locator(f"#btn-{button}").click()
            if button != "upload":
                page.locator("#confirm-ok").click()
            page.wait_for_function(f"window.corral.results.some(r => r.command === "
                                   f"'{button}' && r.ok)", timeout=120000)
        page.wait_for_function("window.corral.state.boats.every(b => b.chain && "
                               "b.chain.state === 'WAITING_START')", timeout=600000)
        page.screenshot(path=str(artefacts / "10-ring-on-stations.png"))
        page.locator("#btn-start").click()
        page.locator("#confirm-ok").click()
        page.wait_for_function("window.corral.state.formation.ring_closed_s !== null || "
                               "window.corral.state.formation.failure", timeout=RING_TIMEOUT_MS)
        f = page.evaluate("window.corral.state.formation")
        page.screenshot(path=str(artefacts / "11-ring-closed.png"))
        assert f["failure"] is None and f["ring_closed_s"] is not None, f
        page.wait_for_function("window.corral.truth && window.corral.truth.booms.length === 4",
                               timeout=30000)
        page.screenshot(path=str(artefacts / "12-ring-booms.png"))
        expect(page.locator("#formation")).to_have_text("RING CLOSED")
        page.close()
    finally:
        serve.stop()
        sim.stop()
