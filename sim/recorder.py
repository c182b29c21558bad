"""`corral sim --record DIR`: camera frames and a ground-truth log, for later issues' tests.

DIR/meta.json      scenario, seed, origin, boats, camera
DIR/truth.jsonl    every 0.1 s: each boat's true pose, speed, roll/pitch, thrust and GPS
                   error, disturbance and IMU biases (the estimates are in the tlog);
                   the current and the wind; hull contacts
DIR/frames.jsonl   one line per frame: time, boat, file, and each target's ground truth
DIR/boat-N/*.png   the frames themselves
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import cv2

from sim.camera import CameraFrame
from sim.fleet import ContactSensor
from sim.world import World

TRUTH_PERIOD_S = 0.1


class Recorder:
    def __init__(self, directory: Path, world: World, contacts: ContactSensor,
                 meta: dict) -> None:
        self.dir = directory
        self.world = world
        self.contacts = contacts
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        self._truth = open(directory / "truth.jsonl", "w")
        self._frames = open(directory / "frames.jsonl", "w")
        self._counts: dict[int, int] = {}
        self._contacts_seen = 0

    def tick(self) -> None:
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
