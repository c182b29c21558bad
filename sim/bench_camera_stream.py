"""`corral bench --camera-stream`: what watching a boat's camera costs its control loop.

Real-time SITL (speedup 1) with the companion's vision on every boat and each boat's MJPEG
server up; the loop's tick timing (`Runner.timing`) with no client, then with one client per
boat reading its stream through `mission.camera_client`, as the station's page would.
"""

from __future__ import annotations

import threading

from autopilot_bridge.link import free_loopback_port, open_link
from companion.clock import process_cpu_s
from companion.video_stream import StreamBind
from mission.camera_client import CameraClientError, read_frames
from sim.bench_vision import column
from sim.scenarios import SCENARIOS
from sim.sitl import Sitl


def stream_loop(boats: int = 2, seconds: float = 8.0, clients: int = 0) -> dict[str, float]:
    """Tick timing over `seconds` of real time with `clients` readers per boat's stream."""
    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    sitl = Sitl(boats, [link], seed=1, speedup=1.0, vision=True, scenario=SCENARIOS["calm"],
                camera_stream=StreamBind("127.0.0.1", 0))
    column(sitl)
    stop = threading.Event()
    received = [0]

    def watch(uri: str) -> None:
        try:
            for _ in read_frames(uri):
                received[0] += 1
                if stop.is_set():
                    return
        except CameraClientError:
            pass

    readers = [threading.Thread(target=watch, args=(b.vehicle.camera.server.stream_url,),
                                daemon=True)
               for b in sitl.boats if b.vehicle.camera is not None for _ in range(clients)]
    try:
        sitl.run(1.0)  # the detector finds its boat before the measurement starts
        for reader in readers:
            reader.start()
        t = sitl.runner.timing
        ticks0, gaps0 = t.ticks, len(t.gaps_s)  # count from here
        wall = sitl.wall
        cpu0, wall0 = process_cpu_s(), wall.now_s()
        sitl.run(seconds)
        cpu_s, wall_s = process_cpu_s() - cpu0, wall.now_s() - wall0
        gaps = sorted(list(t.gaps_s)[gaps0:])
        encoded = sum(b.vehicle.camera.server.frames.encoded
                      for b in sitl.boats if b.vehicle.camera is not None)
        return {"clients_per_boat": clients, "rate_hz": (t.ticks - ticks0) / wall_s,
                "p50_ms": 1000 * gaps[len(gaps) // 2], "p99_ms": 1000 * gaps[int(0.99 * len(gaps))],
                "max_ms": 1000 * gaps[-1], "cpu_share": cpu_s / wall_s,
                "frames_encoded": encoded, "frames_received_per_s": received[0] / seconds}
    finally:
        stop.set()
        sitl.close()


def run(seconds: float = 8.0, boats: int = 2) -> None:
    print(f"camera stream: {boats} boats with vision, real time, {seconds:g} s each")
    print("| clients/boat | loop Hz | p50 gap ms | p99 gap ms | max gap ms | CPU (cores) "
          "| frames encoded | frames received/s |")
    print("|---|---|---|---|---|---|---|---|")
    for clients in (0, 1):
        r = stream_loop(boats, seconds, clients)
        print(f"| {clients} | {r['rate_hz']:.1f} | {r['p50_ms']:.2f} | {r['p99_ms']:.2f} "
              f"| {r['max_ms']:.1f} | {r['cpu_share']:.2f} | {r['frames_encoded']:.0f} "
              f"| {r['frames_received_per_s']:.1f} |", flush=True)


if __name__ == "__main__":
    run()
