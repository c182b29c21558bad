"""`corral sim --record DIR`: camera frames and a ground-truth log, for later issues' tests.

DIR/meta.json      scenario, seed, origin, boats, camera
DIR/truth.jsonl    every 0.1 s: each boat's true pose, speed, roll/pitch, thrust and GPS
                   error, disturbance and IMU biases (the estimates are in the tlog);
                   the current and the wind; hull contacts
DIR/frames.jsonl   one line per frame: time, boat, file, and each target's ground truth
DIR/boat-N/*.png   the frames themselves (none with `--no-frames`)
DIR/formation.jsonl  with `--world` only: every 1 s each boom's line (giver's stern to
                   receiver's bow, system ids) and how much is out; every 5 s the oil
                   particles, whether the ring is closed and the share of oil inside it
                   (`sim.containment`); each latch or refusal as it happens. Positions are
                   east, north metres from the origin in meta.json, to the centimetre.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import cv2

from sim import containment
from sim.camera import CameraFrame
from sim.fleet import ContactSensor
from sim.formation import Formation
from sim.world import World

TRUTH_PERIOD_S = 0.1
BOOM_PERIOD_S = 1.0
OIL_PERIOD_S = 5.0
"""500 particles are 8 kB a line: at 5 s, 1.4 MB in 15 minutes; with four 10 m booms
every 1 s the file is 2.9 MB in 15 minutes (measured)."""


class Recorder:
    def __init__(self, directory: Path, world: World, contacts: ContactSensor,
                 meta: dict, formation: Formation | None = None) -> None:
        self.dir = directory
        self.world = world
        self.contacts = contacts
        self.formation = formation
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        self._truth = open(directory / "truth.jsonl", "w")
        self._frames = open(directory / "frames.jsonl", "w")
        self._counts: dict[int, int] = {}
        self._contacts_seen = 0
        self._formation = open(directory / "formation.jsonl", "w") if formation else None
        self._latches_seen = 0

    def tick(self) -> None:
        if self.formation is not None:
            self._formation_tick(self.formation)
        if not self.world.fires(1.0 / TRUTH_PERIOD_S):
            return
        env = self.world.environment
        boats = []
        for b in self.world.boats:
            body = b.hull.body
            boats.append({
                "id": b.index + 1, "north_m": body.position.y, "east_m": body.position.x,
                "heading_rad": b.hull.heading_rad, "yaw_rate_rad_s": b.hull.yaw_rate_rad_s,
                "vel_ne_m_s": [body.velocity.y, body.velocity.x],
                "roll_rad": b.roll_rad, "pitch_rad": b.pitch_rad,
                "thrust": list(b.hull.command), "gps_error_ne_m": b.gps.error_ne_m.tolist(),
                "disturbance_m_s2": list(b.disturbance_m_s2),
                "accel_bias_m_s2": b.imu.accel_bias_m_s2.tolist(),
                "gyro_bias_rad_s": b.imu.gyro_bias_rad_s.tolist(),
            })
        new = self.contacts.events[self._contacts_seen:]
        self._contacts_seen = len(self.contacts.events)
        line = {"t": round(self.world.time_s, 4), "boats": boats,
                "current_en_m_s": list(env.current_en_m_s), "wind_en_m_s": list(env.wind_en_m_s),
                "contacts": [{"t": c.time_s, "boats": [c.boats[0] + 1, c.boats[1] + 1],
                              "point_en_m": list(c.point_en_m),
                              "closing_speed_m_s": c.closing_speed_m_s} for c in new]}
        self._truth.write(json.dumps(line) + "\n")

    def _formation_tick(self, formation: Formation) -> None:
        fires = self.world.fires
        latches = formation.latches[self._latches_seen:]
        booms_due, oil_due = fires(1.0 / BOOM_PERIOD_S), fires(1.0 / OIL_PERIOD_S)
        if not (latches or booms_due or oil_due):
            return
        self._latches_seen = len(formation.latches)
        line: dict[str, object] = {"t": round(self.world.time_s, 4)}
        if latches:
            line["latches"] = [{
                "t": round(la.time_s, 4), "docker": la.docker + 1, "target": la.target + 1,
                "giver": None if la.giver is None else la.giver + 1,
                "receiver": None if la.receiver is None else la.receiver + 1,
                "closing_speed_m_s": round(la.closing_speed_m_s, 3), "refused": la.refused}
                for la in latches]
        if booms_due or oil_due:
            lines = containment.boom_lines(formation.booms)
            line["booms"] = [{"giver": b.giver + 1, "receiver": b.receiver + 1,
                              "deployed_m": b.deployed_m, "length_m": b.length_m,
                              "points_en_m": _cm(b.points_en_m)} for b in lines]
        if oil_due and formation.oil is not None:
            oil = formation.oil.positions_en_m()
            ring = containment.ring_polygon(lines)
            line["oil_en_m"] = _cm(oil)
            line["ring_closed"] = ring is not None
            line["contained_fraction"] = round(containment.fraction_inside(ring, oil), 4)
        assert self._formation is not None
        self._formation.write(json.dumps(line) + "\n")
        self._formation.flush()  # read live, by the station's page and `corral demo`

    def frame(self, frame: CameraFrame) -> None:
        boat_id = frame.boat_index + 1
        n = self._counts.get(boat_id, 0)
        self._counts[boat_id] = n + 1
        rel = Path(f"boat-{boat_id}") / f"{n:06d}.png"
        (self.dir / rel).parent.mkdir(exist_ok=True)
        cv2.imwrite(str(self.dir / rel), frame.image)
        targets = []
        for t in frame.targets:
            d = asdict(t)
            d["boat"] = t.boat_index + 1
            d["occluded_by"] = [i + 1 for i in t.occluded_by]
            del d["boat_index"]
            d["bearing_deg"] = math.degrees(t.bearing_rad)
            targets.append(d)
        self._frames.write(json.dumps({"t": round(frame.time_s, 4), "boat": boat_id,
                                       "file": str(rel), "targets": targets}) + "\n")

    def close(self) -> None:
        self._truth.close()
        self._frames.close()
        if self._formation is not None:
            self._formation.close()


def _cm(points: object) -> list[list[float]]:
    return [[round(float(x), 2), round(float(y), 2)] for x, y in points]  # type: ignore[attr-defined]
