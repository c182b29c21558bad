"""50 boats on the page: every one the fleet sends shows, where it said it was, and keeps
moving. The update rate itself is measured, not asserted (`python -m tests.web.fifty`)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

from tests.web.fifty import BOATS, Rig, measure, open_page


def test_fifty_boats_show_where_they_said_and_keep_moving(browser, artefacts) -> None:  # type: ignore[no-untyped-def]
    rig = Rig.start(artefacts / "fifty-test")
    try:
        page = open_page(browser, rig.serve.url)
        figures = measure(page, 4.0)
        s = page.evaluate("window.corral.state")
        page.screenshot(path=str(artefacts / "08-fifty-boats.png"))
        page.close()
    finally:
        rig.stop()
    (artefacts / "fifty-test" / "figures.json").write_text(json.dumps(figures, indent=1))
    assert [b["system_id"] for b in s["boats"]] == list(range(1, BOATS + 1))
    for b in s["boats"]:
        # where the boat said it was at its own time (the map's reference is the fleet's
        # origin): degE7 on the wire and centimetres on the page
        n, e = rig.fleet.position_ne_m(b["system_id"], b["boot_s"])
        assert b["en_m"] == pytest.approx([e, n], abs=0.03), b
        assert b["heading_deg"] == pytest.approx(
            rig.fleet.heading_deg(b["boot_s"], b["system_id"]), abs=0.011)
        assert b["mode"] == "HOLD" and not b["lost"]
    assert figures["boats"] == BOATS
    # every boat moved on the page more than once in 4 s (the rate is the measurement's)
    assert figures["boat_updates_per_s_min"] * figures["seconds"] >= 2
