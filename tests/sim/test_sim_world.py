"""`corral sim --world`: the SITL's boats start where the file says, a docking contact
latches a boom the vehicle feels through its contact switch, and it is all recorded."""

from __future__ import annotations

import json
import math
from pathlib import Path

from autopilot_bridge.link import open_link
from companion.geo import LocalFrame
from sim.cli import main as sim_main
from sim.containment import lines_from_record, ring_polygon
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl
from sim.world import DEFAULT_ORIGIN
from sim.world_file import BoatStart, Spill, WorldFile
from tests.sitl.sim_process import free_udp_port

FRAME = LocalFrame(*DEFAULT_ORIGIN)


def world(*ne_heading: tuple[float, float, float], particles: int = 0) -> WorldFile:
    boats = tuple(BoatStart(*FRAME.to_lat_lon(n, e), h, 6.0) for n, e, h in ne_heading)
    spill = Spill(None, DEFAULT_ORIGIN, 1.0, particles) if particles else None
    return WorldFile(*DEFAULT_ORIGIN, boats, spill, 0.5)


def test_a_boat_pushed_bow_first_into_another_latches_and_its_autopilot_feels_it(
        tmp_path: Path) -> None:
    # Boat 1 heading north at the origin; boat 2 astern, bow 0.3 m short of 1's stern.
    spec = world((0.0, 0.0, 0.0), (-1.3, 0.0, 0.0), (0.0, 8.0, 90.0), particles=30)
    sitl = Sitl(3, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=2, speedup=0.0,
                scenario=SCENARIOS["calm"], world_file=spec, record_dir=tmp_path / "rec")
    try:
        hulls = [b.hull for b in sitl.world.boats]
        for hull, (n, e, h) in zip(hulls, ((0.0, 0.0, 0.0), (-1.3, 0.0, 0.0),
                                           (0.0, 8.0, 90.0)), strict=True):
            assert math.isclose(hull.body.position.y, n, abs_tol=1e-6)  # where the file said
            assert math.isclose(hull.body.position.x, e, abs_tol=1e-6)
            assert math.isclose(math.degrees(hull.heading_rad), h, abs_tol=1e-6)
        hulls[1].body.velocity = (0.0, 0.4)  # a shove north, disarmed: it coasts into 1
        formation = sitl.formation
        assert formation is not None
        while not formation.latches:
            assert sitl.world.time_s < 3.0
            sitl.step()
        sitl.step()  # the boards' next read
        (latch,) = formation.latches
        assert (latch.giver, latch.receiver) == (0, 1) and latch.refused == ""
        contact = [b.autopilot.contact for b in sitl.boats]
        assert contact[1] is not None and contact[1].touching  # the vehicle felt it
        assert contact[2] is not None and not contact[2].touching
        sitl.run(2.0)  # and it is recorded
    finally:
        sitl.close()
    lines = [json.loads(s) for s in (tmp_path / "rec" / "formation.jsonl").read_text()
             .splitlines()]
    (recorded,) = [la for line in lines for la in line.get("latches", [])]
    assert (recorded["giver"], recorded["receiver"], recorded["docker"]) == (1, 2, 2)
    assert lines[-1]["booms"][0]["giver"] == 1
    (line,) = lines_from_record(lines[-1])
    assert (line.giver, line.receiver, line.length_m) == (0, 1, 6.0)
    assert ring_polygon(lines_from_record(lines[-1])) is None  # one boom is no ring
    meta = json.loads((tmp_path / "rec" / "meta.json").read_text())
    assert meta["world"]["boats"][2]["heading_deg"] == 90.0


def test_a_bump_the_latch_refuses_leaves_the_dock_switch_open() -> None:
    """Too fast (1.5 m/s against the latch's 1.0 m/s): refused, and the vehicle must not
    read it as a dock (the switch is the latch's, not the hull's)."""
    spec = world((0.0, 0.0, 0.0), (-1.3, 0.0, 0.0))
    sitl = Sitl(2, [open_link(f"udpout:127.0.0.1:{free_udp_port()}")], seed=2, speedup=0.0,
                scenario=SCENARIOS["calm"], world_file=spec)
    try:
        sitl.world.boats[1].hull.body.velocity = (0.0, 1.5)
        formation = sitl.formation
        assert formation is not None
        while not formation.latches:
            assert sitl.world.time_s < 3.0
            sitl.step()
        felt = False
        for _ in range(20):  # the next reads, for longer than the switch would hold
            sitl.step()
            contact = sitl.boats[1].autopilot.contact
            felt = felt or (contact is not None and contact.touching)
        assert formation.latches[0].refused and formation.latches[0].giver is None
        assert not felt
    finally:
        sitl.close()


def test_corral_sim_runs_a_world_file(tmp_path: Path) -> None:
    path = tmp_path / "w.json"
    path.write_text(world((0.0, 0.0, 0.0), (0.0, 6.0, 0.0), particles=20).to_json())
    rec = tmp_path / "rec"
    assert sim_main(["--world", str(path), "--speedup", "0", "--duration", "6",
                     "--state-dir", str(tmp_path / "state"), "--record", str(rec),
                     "--gcs", f"udpout:127.0.0.1:{free_udp_port()}"]) == 0
    lines = [json.loads(s) for s in (rec / "formation.jsonl").read_text().splitlines()]
    (oil,) = [line for line in lines if "oil_en_m" in line]
    assert len(oil["oil_en_m"]) == 20 and oil["ring_closed"] is False
    assert oil["contained_fraction"] == 0.0
    assert all(math.hypot(*p) < 1.1 for p in oil["oil_en_m"])  # a 1 m disc, 5 s of calm
