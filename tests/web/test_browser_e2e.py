"""End to end in headless Debian Chromium: `corral sim` with 4 boats, `corral station serve`
in front of it, and the page driven as an operator would — boats appear, a spill is drawn
by mouse and by touch, a plan is made and uploaded, the boats are armed after a
confirmation and sent to their stations; a page without the token is refused; a camera
view is asked of a boat. Screenshots go to tmp/artefacts/web/."""

from __future__ import annotations

import json
import math
import urllib.request

import pytest
from playwright.sync_api import expect

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

from companion.geo import LocalFrame
from sim.sitl import BOAT_SPACING_M
from sim.world import DEFAULT_ORIGIN
from tests.web.harness import TOKEN, ServeProcess

VIEW = {"width": 1400, "height": 860}
BOOM_M = 15.0
SPILL_R_M = 3.0


@pytest.fixture(scope="module")
def served(sim4, artefacts):  # type: ignore[no-untyped-def]
    """This module's server: the map's reference is the simulator's origin, so a boat's
    metres can be checked against where the simulator put it."""
    _, port, tmp = sim4
    s = ServeProcess(port, artefacts / "serve-e2e", "--frames-dir", str(tmp / "state"),
                     "--reference", f"{DEFAULT_ORIGIN[0]},{DEFAULT_ORIGIN[1]}").start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def page(browser, served):  # type: ignore[no-untyped-def]
    ctx = browser.new_context(viewport=VIEW, bypass_csp=True)  # for wait_for_function's eval
    p = ctx.new_page()
    p.errors = []
    p.on("pageerror", lambda e: p.errors.append(str(e)))
    p.goto(served.url + f"#token={TOKEN}")
    yield p
    ctx.close()


def state(page) -> dict:  # type: ignore[no-untyped-def]
    return page.evaluate("window.corral.state")


def canvas_px(page, east_m: float, north_m: float) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """Where a point in metres is on the screen, from the page's view (centre, scale)."""
    v = page.evaluate("({...window.corral.view})")
    box = page.locator("#map").bounding_box()
    return (box["x"] + box["width"] / 2 + (east_m - v["e"]) * v["pxPerM"],
            box["y"] + box["height"] / 2 - (north_m - v["n"]) * v["pxPerM"])


def test_the_page_shows_the_four_boats_where_the_simulator_put_them(page, artefacts) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_function("window.corral.authed === true", timeout=15000)
    page.wait_for_function("document.querySelectorAll('#boats tbody tr').length === 4 && "
                           "window.corral.state.boats.every(b => b.en_m && b.battery_pct !== null)",
                           timeout=30000)
    s = state(page)
    assert [b["system_id"] for b in s["boats"]] == [1, 2, 3, 4]
    for b in s["boats"]:  # line abreast, heading north (sim.sitl), GPS error of a few m
        east, north = b["en_m"]
        k = b["system_id"] - 1
        assert math.hypot(east - k * BOAT_SPACING_M, north) < 6.0, b
        assert b["mode"] == "HOLD" and b["lost"] is False and b["battery_pct"] == 100
    rows = page.locator("#boats tbody tr")
    assert rows.nth(0).locator("td").nth(1).inner_text().startswith("HOLD")
    assert page.locator("#who").inner_text().startswith("operator@")
    page.locator("#btn-fit").click()
    page.screenshot(path=str(artefacts / "01-boats.png"))
    assert page.errors == []


def draw_circle(page, centre: tuple[float, float], radius_m: float) -> None:  # type: ignore[no-untyped-def]
    page.locator("[data-tool=circle]").click()
    x0, y0 = canvas_px(page, *centre)
    x1, y1 = canvas_px(page, centre[0] + radius_m, centre[1])
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move((x0 + x1) / 2, y0, steps=3)
    page.mouse.move(x1, y1, steps=3)
    page.mouse.up()


def test_a_spill_too_large_for_the_booms_is_refused_with_the_planners_reason(page) -> None:  # type: ignore[no-untyped-def]
    draw_circle(page, (9.0, 12.0), 20.0)
    page.fill("#boom", str(BOOM_M))
    page.locator("#btn-plan").click()
    expect(page.locator("#status")).to_contain_text("too large for 4 booms of 15 m")
    assert state(page)["plan"] is None


def test_draw_a_circle_and_plan(page, artefacts) -> None:  # type: ignore[no-untyped-def]
    s = state(page)
    centre = (sum(b["en_m"][0] for b in s["boats"]) / 4, 12.0)
    page.locator("[data-tool=circle]").click()
    x0, y0 = canvas_px(page, *centre)
    x1, y1 = canvas_px(page, centre[0] + SPILL_R_M, centre[1])
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move((x0 + x1) / 2, y0, steps=3)
    page.mouse.move(x1, y1, steps=3)
    page.mouse.up()
    spill = page.evaluate("window.corral.spill")
    px_per_m = page.evaluate("window.corral.view.pxPerM")
    assert spill["kind"] == "circle"
    assert spill["radius_m"] == pytest.approx(SPILL_R_M, abs=1.5 / px_per_m)
    assert spill["east_m"] == pytest.approx(centre[0], abs=1.5 / px_per_m)
    page.fill("#boom", str(BOOM_M))
    page.locator("#btn-plan").click()
    page.wait_for_function("window.corral.state.plan !== null", timeout=20000)
    plan = state(page)["plan"]
    assert sorted(plan["order"]) == [1, 2, 3, 4]
    # The planner's region came back through lat/lon: the circle the mouse drew.
    region = plan["region"]
    ce = sum(p[0] for p in region[:-1]) / (len(region) - 1)
    cn = sum(p[1] for p in region[:-1]) / (len(region) - 1)
    assert (ce, cn) == pytest.approx((spill["east_m"], spill["north_m"]), abs=0.05)
    radii = [math.hypot(p[0] - ce, p[1] - cn) for p in region]
    assert min(radii) == pytest.approx(spill["radius_m"], rel=0.02)
    # Stations round it, outside the oil, neighbours closer than a boom.
    st = [plan["stations"][str(sid)] for sid in plan["order"]]
    for p in st:
        assert math.hypot(p[0] - ce, p[1] - cn) > spill["radius_m"]
    for a, b in zip(st, st[1:] + st[:1], strict=True):
        assert math.dist(a, b) < BOOM_M
    expect(page.locator("#status")).to_contain_text("chain")
    page.screenshot(path=str(artefacts / "02-plan.png"))


def test_load_a_spill_and_a_shoreline_from_geojson_and_plan(page, artefacts, tmp_path) -> None:  # type: ignore[no-untyped-def]
    frame = LocalFrame(*DEFAULT_ORIGIN)  # the page's reference point in this module

    def lon_lat(e: float, n: float) -> list[float]:
        lat, lon = frame.to_lat_lon(n, e)
        return [lon, lat]

    square_en = [(7.0, 10.0), (11.0, 10.0), (11.0, 14.0), (7.0, 14.0), (7.0, 10.0)]
    shore_en = [(-10.0, 30.0), (5.0, 32.0), (30.0, 29.0)]
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "slick"},
         "geometry": {"type": "Polygon", "coordinates": [[lon_lat(*p) for p in square_en]]}},
        {"type": "Feature", "properties": {"role": "shoreline"},
         "geometry": {"type": "LineString", "coordinates": [lon_lat(*p) for p in shore_en]}}]}
    path = tmp_path / "slick.geojson"
    path.write_text(json.dumps(doc))
    page.set_input_files("#geojson", str(path))
    expect(page.locator("#status")).to_contain_text("spill and shoreline loaded")
    shore = page.evaluate("window.corral.shoreline")
    assert shore[0] == [pytest.approx(list(p), abs=0.01) for p in shore_en]
    page.locator("#btn-plan").click()
    page.wait_for_function("window.corral.state.plan && "
                           "window.corral.state.plan.note.includes('chain') && "
                           "window.corral.state.plan.region.length === 5", timeout=20000)
    region = state(page)["plan"]["region"]
    got = sorted(tuple(p) for p in region[:-1])
    assert got == [pytest.approx(p, abs=0.011) for p in sorted(square_en[:-1])]
    page.screenshot(path=str(artefacts / "02b-geojson-plan.png"))


def test_draw_a_polygon_by_touch_and_a_rubber_band(browser, served, artefacts) -> None:  # type: ignore[no-untyped-def]
    ctx = browser.new_context(viewport={"width": 900, "height": 1100}, has_touch=True,
                              is_mobile=True, bypass_csp=True)
    p = ctx.new_page()
    try:
        p.goto(served.url)
        p.wait_for_function("window.corral.state && window.corral.state.reference",
                            timeout=15000)
        p.locator("[data-tool=polygon]").tap()
        corners = [(4.0, 8.0), (12.0, 8.0), (12.0, 16.0), (4.0, 16.0)]
        for e, n in corners:
            p.touchscreen.tap(*canvas_px(p, e, n))
        p.touchscreen.tap(*canvas_px(p, *corners[0]))  # the first corner again closes it
        spill = p.evaluate("window.corral.spill")
        tol = 1.5 / p.evaluate("window.corral.view.pxPerM")
        assert spill["kind"] == "polygon" and len(spill["points_en_m"]) == 4
        for got, want in zip(spill["points_en_m"], corners, strict=True):
            assert got == pytest.approx(want, abs=tol)
        p.screenshot(path=str(artefacts / "03-touch-polygon.png"))
        p.locator("[data-tool=band]").tap()
        p.close()
        p = ctx.new_page()  # the rubber band with a mouse (the paper's Fig. 2 window)
        p.goto(served.url)
        p.wait_for_function("window.corral.state && window.corral.state.reference",
                            timeout=15000)
        p.locator("[data-tool=band]").click()
        a, b = canvas_px(p, 2.0, 6.0), canvas_px(p, 14.0, 18.0)
        p.mouse.move(*a)
        p.mouse.down()
        p.mouse.move(*b, steps=5)
        p.mouse.up()
        spill = p.evaluate("window.corral.spill")
        xs = sorted(q[0] for q in spill["points_en_m"])
        ys = sorted(q[1] for q in spill["points_en_m"])
        assert (xs[0], xs[-1], ys[0], ys[-1]) == pytest.approx((2.0, 14.0, 6.0, 18.0), abs=tol)
    finally:
        ctx.close()


def test_upload_then_arm_only_after_confirmation_then_to_the_stations(page, artefacts) -> None:  # type: ignore[no-untyped-def]
    page.locator("#btn-upload").click()
    page.wait_for_function("window.corral.results.some(r => r.command === 'upload')",
                           timeout=60000)
    up = page.evaluate("window.corral.results.filter(r => r.command === 'upload').pop()")
    assert up["ok"], up
    assert "identical" in up["text"]
    page.locator("#btn-arm").click()
    assert page.locator("#confirm").is_visible()
    page.locator("#confirm-cancel").click()
    expect(page.locator("#status")).to_contain_text("arm: cancelled")
    page.wait_for_timeout(1500)
    assert not any(b["armed"] for b in state(page)["boats"])
    page.locator("#btn-arm").click()
    page.locator("#confirm-ok").click()
    page.wait_for_function("window.corral.state.boats.every(b => b.armed)", timeout=20000)
    page.locator("#btn-auto").click()
    page.locator("#confirm-ok").click()
    page.wait_for_function("window.corral.state.boats.every(b => b.mode === 'AUTO' && "
                           "/NAV_WAYPOINT|WAIT_FORMATION_START/.test(b.step))", timeout=30000)
    page.wait_for_timeout(3000)  # let them start towards their stations for the picture
    page.screenshot(path=str(artefacts / "04-to-stations.png"))
    texts = [e["text"] for e in page.evaluate("window.corral.events")]
    assert any(t.startswith("operator@") and "arm" in t for t in texts)


def test_a_page_without_the_token_is_refused(browser, served, artefacts) -> None:  # type: ignore[no-untyped-def]
    """A fresh profile (no token stored), and the page under its own Content-Security-
    Policy (no bypass here): it works, breaks none of it, and its commands are refused."""
    ctx = browser.new_context(viewport=VIEW)
    p = ctx.new_page()
    console: list[str] = []
    p.on("console", lambda m: console.append(m.text))
    try:
        p.goto(served.url)
        expect(p.locator("#boats tbody tr")).to_have_count(4, timeout=15000)
        expect(p.locator("#who")).to_have_text("not signed in")
        p.locator("#btn-pause").click()
        expect(p.locator("#status")).to_contain_text("pause refused: not authenticated")
        refused = p.evaluate("window.corral.refused[0]")
        assert refused["command"] == "pause" and "not authenticated" in refused["reason"]
        p.screenshot(path=str(artefacts / "06-refused.png"))
        modes = {b["mode"] for b in p.evaluate("window.corral.state.boats")}
        assert "LOITER" not in modes
    finally:
        ctx.close()
    assert not [c for c in console if "Content Security Policy" in c], console
    req = urllib.request.Request(served.url + "api/log",
                                 headers={"Authorization": f"Bearer {TOKEN}"})
    with urllib.request.urlopen(req, timeout=5) as r:
        log = json.loads(r.read())
    pauses = [e for e in log if e["command"] == "pause"]
    assert pauses and pauses[-1]["who"].startswith("unauthenticated@127.0.0.1")
    assert pauses[-1]["outcome"].startswith("refused: not authenticated")
    with open(served.command_log) as f:  # and in the server's own log file
        assert "pause from unauthenticated@127.0.0.1: refused" in f.read()


def test_a_camera_view_asks_the_vehicle(page, artefacts) -> None:  # type: ignore[no-untyped-def]
    """The sim here runs no vision: the vehicle's own answer to the capture command over
    MAVLink (UNSUPPORTED: "no camera snapshots here") shows in the view."""
    page.locator("#boats tbody tr[data-sid='1'] button.cam").click()
    page.wait_for_function("(window.corral.state.cameras['1'] || {}).answer", timeout=15000)
    assert state(page)["cameras"]["1"]["answer"] == "UNSUPPORTED"
    expect(page.locator(".camera[data-sid='1'] .cap")).to_contain_text("UNSUPPORTED")
    page.wait_for_timeout(3000)  # six captures' worth at 2 a second: the boat is not pestered
    said = [e for e in page.evaluate("window.corral.events")
            if "no camera snapshots" in e["text"]]
    assert 1 <= len(said) <= 2, said
    page.screenshot(path=str(artefacts / "07-camera-unsupported.png"))
