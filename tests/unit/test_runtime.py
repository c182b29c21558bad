"""The one runtime: fault isolation, stopping, pacing inputs, and slow work stamped in time."""

from __future__ import annotations

import threading

import pytest
from pymavlink import mavutil

from autopilot_bridge.link import open_link
from autopilot_bridge.router import Router
from companion.clock import SimClock, WallClock
from companion.modes import Mode
from companion.runtime import SLOW_WORK_LATENCY_S, Boat, Runner, build_boat
from companion.worker import LockstepWorker, ThreadWorker
from sim.world import SimBoards, World
from tests.sitl.sim_process import free_udp_port


class BrokenBoards(SimBoards):
    """Real simulated boards whose sensor read starts raising after `after_s`."""

    def __init__(self, boat, world: World, after_s: float) -> None:  # type: ignore[no-untyped-def]
        super().__init__(boat)
        self.world, self.after_s, self.stops = world, after_s, 0

    def read(self):  # type: ignore[no-untyped-def]
        if self.world.time_s >= self.after_s:
            raise RuntimeError("sensor board returned garbage")
        return super().read()

    def command_thrusters(self, left: float, right: float) -> None:
        if left == right == 0.0:
            self.stops += 1
        super().command_thrusters(left, right)


def two_boats(after_s: float, port: int) -> tuple[World, Runner, BrokenBoards]:
    world = World(seed=1)
    router = Router([open_link(f"udpout:127.0.0.1:{port}")], WallClock())
    broken = BrokenBoards(world.add_boat(0.0, 0.0, 0.0), world, after_s)
    fine = SimBoards(world.add_boat(0.0, 6.0, 0.0))
    wall = WallClock()
    boats = [build_boat(broken, world.clock, router, wall, None, system_id=1),
             build_boat(fine, world.clock, router, wall, None, system_id=2)]
    return world, Runner(router, boats, world.clock, speedup=0.0, plant=world, wall=wall,
                         tick_s=world.spec.dt_s), broken


def test_a_boat_whose_step_raises_holds_with_thrusters_off_and_the_other_flies_on() -> None:
    port = free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="all")
    world, runner, broken = two_boats(after_s=3.0, port=port)
    a, b = (boat.autopilot for boat in runner.boats)
    for ap in (a, b):
        ap.set_mode(Mode.MANUAL)
        assert ap.arm(force=True).accepted
    runner.on_tick = lambda: [ap.manual_control(1.0, 0.0) for ap in (a, b)]  # a GCS's stick
    runner.run(6.0)
    assert world.time_s == pytest.approx(6.0)
    assert runner.boats[0].faults > 250 and runner.boats[1].faults == 0
    assert a.mode is Mode.HOLD
    assert world.boats[0].hull.body.velocity.length < world.boats[1].hull.body.velocity.length
    assert broken.stops >= runner.boats[0].faults  # thrusters stopped on every failed tick
    said = []
    while (msg := gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)) is not None:
        said.append((msg.get_srcSystem(), msg.severity, msg.text))
    faults = [s for s in said if "Control fault" in s[2]]
    assert faults == [(1, mavutil.mavlink.MAV_SEVERITY_CRITICAL,
                       "Control fault, HOLD: RuntimeError")]  # once, not every tick
    gcs.close()
    runner.close()


def one_boat(seed: int = 1) -> tuple[World, Router, Boat]:
    """A world with one real boat stack on it, its link sending to a port nobody reads."""
    world = World(seed=seed)
    router = Router([open_link(f"udpout:127.0.0.1:{free_udp_port()}")], WallClock())
    boat = build_boat(SimBoards(world.add_boat(0.0, 0.0, 0.0)), world.clock, router,
                      WallClock(), None, system_id=1)
    return world, router, boat


def test_stop_ends_a_slow_real_time_run_while_it_waits() -> None:
    world, router, boat = one_boat()
    # One tick per 10^4 wall seconds: after its first tick the loop waits, and must still
    # notice a stop() that arrives from another thread while it does.
    ticked = threading.Event()
    runner = Runner(router, [boat], world.clock, speedup=1e-6, plant=world,
                    on_tick=ticked.set)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    assert ticked.wait(30.0)
    threading.Event().wait(0.3)  # well into the wait
    assert thread.is_alive()
    runner.stop()
    thread.join(timeout=30.0)
    assert not thread.is_alive()
    assert world.step_count == 1
    runner.close()


def test_slow_work_comes_back_on_the_loop_stamped_and_a_latency_later_in_sitl() -> None:
    world, router, boat = one_boat()
    runner = Runner(router, [boat], world.clock, speedup=0.0, plant=world)
    got: list = []
    runner.run(1.0)
    frame_time = world.time_s
    assert runner.submit(lambda: "target at (312, 240) px", frame_time,
                         lambda r: got.append((world.time_s, r)))
    assert not runner.submit(lambda: "next frame", frame_time, got.append)  # detector busy
    runner.run(1.0)
    [(delivered_at, result)] = got
    assert result.value == "target at (312, 240) px" and result.stamp_s == frame_time
    # Released SLOW_WORK_LATENCY_S after the frame, on the first tick at or past it.
    assert delivered_at == pytest.approx(frame_time + SLOW_WORK_LATENCY_S, abs=0.011)
    runner.close()


def test_a_failing_hook_or_telemetry_update_is_counted_and_the_loop_flies_on() -> None:
    world, router, boat = one_boat()

    def broken_streams(now_s: float) -> None:
        raise OverflowError("cannot convert float infinity to integer")

    boat.vehicle.streams.update = broken_streams  # type: ignore[method-assign]
    runner = Runner(router, [boat], world.clock, speedup=0.0, plant=world,
                    on_tick=lambda: 1 / 0)
    runner.run(2.0)
    assert world.time_s == pytest.approx(2.0)
    assert runner.tick_faults == 200 and boat.link_faults > 0 and boat.faults == 0
    runner.close()


@pytest.mark.parametrize("speedup", [float("nan"), float("inf"), -1.0])
def test_the_runner_refuses_a_speedup_that_is_not_a_finite_non_negative_number(
        speedup: float) -> None:
    router = Router([], WallClock())
    with pytest.raises(ValueError, match="speedup"):
        Runner(router, [], SimClock(), speedup=speedup, plant=World(seed=0))


@pytest.mark.parametrize("duration", [0.0, -1.0, float("nan")])
def test_the_runner_refuses_a_duration_that_is_not_positive(duration: float) -> None:
    world = World(seed=0)
    runner = Runner(Router([], WallClock()), [], world.clock, speedup=0.0, plant=world)
    with pytest.raises(ValueError, match="duration"):
        runner.run(duration)


def test_without_a_simulated_plant_the_runner_is_real_time_only() -> None:
    with pytest.raises(ValueError, match="real time"):
        Runner(Router([], WallClock()), [], WallClock(), speedup=0.0)


def test_lockstep_results_arrive_after_their_latency_stamped_with_the_frame_time() -> None:
    clock = SimClock()
    worker = LockstepWorker(clock, latency_s=0.3)
    clock.advance(1.0)
    assert worker.submit(lambda: "boat at 120 px", stamp_s=0.95)
    assert not worker.submit(lambda: "second frame", stamp_s=1.0)  # depth 1: refused
    clock.advance(0.24)
    assert worker.results() == []  # ready at max(0.95, 1.0) + 0.3 = 1.3
    clock.advance(0.06)
    [result] = worker.results()
    assert result.ok and result.value == "boat at 120 px"
    assert result.stamp_s == 0.95 and result.done_s == pytest.approx(1.3)
    assert not worker.busy


def test_a_failing_job_is_a_result_with_its_error_not_a_crash() -> None:
    clock = SimClock()
    worker = LockstepWorker(clock, latency_s=0.0)
    worker.submit(lambda: 1 / 0, stamp_s=0.0)
    [result] = worker.results()
    assert not result.ok and "ZeroDivisionError" in (result.error or "")


def test_the_thread_worker_runs_jobs_off_the_caller_and_keeps_their_stamps() -> None:
    clock = SimClock()
    worker = ThreadWorker(clock)
    started = threading.Event()
    release = threading.Event()
    caller = threading.get_ident()

    def job() -> int:
        started.set()
        release.wait(10.0)
        return threading.get_ident()

    assert worker.submit(job, stamp_s=2.5)
    assert started.wait(10.0)
    assert worker.results() == [] and worker.busy
    release.set()
    results: list = []
    for _ in range(1000):
        results = worker.results()
        if results:
            break
        threading.Event().wait(0.01)
    [result] = results
    assert result.value != caller and result.stamp_s == 2.5
    worker.close()


@pytest.mark.parametrize("stamp", [float("nan"), float("inf")])
def test_workers_refuse_a_stamp_that_is_not_a_time(stamp: float) -> None:
    for worker in (LockstepWorker(SimClock(), 0.1), ThreadWorker(SimClock())):
        with pytest.raises(ValueError, match="stamp"):
            worker.submit(lambda: None, stamp)
        worker.close()


def test_a_gps_outage_in_auto_is_critical_in_the_heartbeat_not_active() -> None:
    """NO_FIX fixes keep arriving in an outage: news, but no position to steer by."""
    import dataclasses

    from companion.modes import Mode
    from sim.sensors import SensorSpec

    world, router, stack = one_boat(seed=3)
    boat = world.boats[0]
    runner = Runner(router, [stack], world.clock, speedup=0.0, plant=world)
    ap = stack.autopilot
    runner.run(5.0)
    assert ap.arm().accepted and ap.set_mode(Mode.LOITER).accepted
    heartbeat = stack.vehicle.telemetry.heartbeat
    assert heartbeat().system_status == mavutil.mavlink.MAV_STATE_ACTIVE
    # The receiver loses every satellite for a long while, as under a bridge.
    boat.gps.spec = dataclasses.replace(SensorSpec(), gps_outage_rate_per_h=1e9,
                                        gps_outage_mean_s=1e6)
    runner.run(3.0)
    assert boat.gps.sample(boat.truth(world.time_s)).fix_type < 2  # fixes still come
    assert heartbeat().system_status == mavutil.mavlink.MAV_STATE_CRITICAL
    runner.close()
