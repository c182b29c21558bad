"""The soak in CI size: minutes instead of hours, the episodes packed closer together.

What is judged comes from outside the boats: heartbeat gaps as the ground station hears
them over the socket, the process's memory, and table sizes that must stop growing once
the first episodes have been through. `corral bench --soak` runs the two-hour form.
"""

from __future__ import annotations

import pytest

from autopilot_bridge.dialect import mavlink as M
from sim.soak import SoakReport, SoakSpec, run

CI_SPEC = SoakSpec(boats=2, duration_s=400.0, seed=3, link_loss_every_s=100.0,
                   link_loss_s=15.0, reconnect_every_s=80.0, reconnect_away_s=4.0,
                   gps_outage_every_s=130.0, gps_outage_s=20.0, sample_every_s=10.0)
HEARTBEAT_GAP_MAX_S = 1.5  # 1 Hz, plus the loop's and the GCS's polling granularity


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> SoakReport:
    return run(CI_SPEC, tmp_path_factory.mktemp("soak"))


def test_every_episode_happened(report: SoakReport) -> None:
    assert report.episodes == {"link_loss": 4, "reconnect": 5, "gps_outage": 3}
    # Each GPS outage, as the GCS saw it: SYS_STATUS's GPS health bit went and came back.
    assert report.health_changes["SENSOR_GPS bad"] == 3
    assert report.health_changes["SENSOR_GPS ok"] == 3


def test_no_heartbeat_missed_outside_the_episodes(report: SoakReport) -> None:
    for sysid in (1, 2):
        hb = report.heartbeats[sysid]
        assert hb.max_gap_s <= HEARTBEAT_GAP_MAX_S, (sysid, hb)
        # Link loss hides them as it should, and they come back after every episode.
        assert hb.max_excused_gap_s >= CI_SPEC.link_loss_s
        expected = CI_SPEC.duration_s - 4 * CI_SPEC.link_loss_s - 5 * CI_SPEC.reconnect_away_s
        assert hb.count >= 0.9 * expected, (sysid, hb.count)


def test_no_growth_in_memory_or_tables(report: SoakReport) -> None:
    for table in report.samples[-1].sizes:
        assert report.growth(table) <= 0, (table, [s.sizes[table] for s in report.samples])
    assert report.samples[-1].sizes["link peers"] == 1  # the GCS's old ports expired
    assert report.samples[-1].sizes["router parsers"] == 1
    assert report.growth("rss_mb") <= 3.0, [s.rss_mb for s in report.samples]


def test_signed_commands_get_through_and_only_duplicates_are_refused(report: SoakReport) -> None:
    started = report.acks[f"{M.MAV_CMD_MISSION_START}:{M.MAV_RESULT_ACCEPTED}"]
    assert started >= 1 and report.missions_started >= started
    # The link duplicates 1 % of datagrams: the copies are replays and refused as such.
    assert set(report.signing_rejected) <= {"replayed"}
    assert any("Mission complete" in text for text in report.statustext)

