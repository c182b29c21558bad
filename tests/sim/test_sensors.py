"""Each sensor model against the statistics it is configured with."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.geo import LocalFrame
from sim.sensors import GpsModel, ImuModel, SensorSpec, TrueState

AT_REST = TrueState(0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0), 0.0, 0.0)


def test_gps_error_has_the_configured_sigma_and_correlation_time() -> None:
    spec = SensorSpec(gps_white_m=0.0, gps_satellites_sigma=0.0, gps_outage_rate_per_h=0.0)
    frame = LocalFrame(30.0, -96.0)
    errors = []
    for seed in range(8):
        gps = GpsModel(spec, frame, np.random.default_rng(seed))
        for _ in range(2 * 3600):  # an hour at 2 Hz
            fix = gps.sample(AT_REST)
            errors.append(frame.to_ne_m(fix.lat_deg, fix.lon_deg)[0])
    e = np.array(errors).reshape(8, -1)
    assert math.isclose(e.std(), spec.gps_sigma_m, rel_tol=0.15)
    lag = round(spec.gps_tau_s * spec.gps_rate_hz)  # one correlation time
    rho = np.mean([np.corrcoef(run[:-lag], run[lag:])[0, 1] for run in e])
    assert math.isclose(rho, math.exp(-1), abs_tol=0.12)  # correlated, not white
    one_step = np.mean([np.corrcoef(run[:-1], run[1:])[0, 1] for run in e])
    assert one_step > 0.95


def test_imu_bias_follows_its_random_walk() -> None:
    spec = SensorSpec()
    seconds = 20.0
    steps = round(seconds * spec.imu_rate_hz)
    finals = []
    for seed in range(100):
        imu = ImuModel(spec, np.random.default_rng(seed))
        for _ in range(steps):
            imu.sample(AT_REST)
        finals.append(imu.accel_bias_m_s2.copy())
    # Var b(t) = σ_b² t for a walk started at zero
    expected = spec.accel_bias_walk_m_s2_sqrt_s * math.sqrt(seconds)
    assert math.isclose(np.std(finals), expected, rel_tol=0.1)


def test_accelerometer_sees_gravity_through_roll_and_pitch() -> None:
    imu = ImuModel(SensorSpec(accel_sigma_m_s2=0.0, accel_bias_walk_m_s2_sqrt_s=0.0),
                   np.random.default_rng(0))
    tilted = TrueState(0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0), 0.0, 0.0,
                       roll_rad=math.radians(10), pitch_rad=math.radians(5))
    ax, ay, az = imu.sample(tilted).accel_m_s2
    g = 9.80665
    assert math.isclose(ax, g * math.sin(math.radians(5)), rel_tol=1e-6)
    assert math.isclose(ay, -g * math.cos(math.radians(5)) * math.sin(math.radians(10)),
                        rel_tol=1e-6)
    assert math.isclose(math.sqrt(ax**2 + ay**2 + az**2), g, rel_tol=1e-6)


def test_gyro_turns_euler_angle_rates_into_body_rates() -> None:
    quiet = SensorSpec(gyro_sigma_rad_s=0.0, gyro_bias_walk_rad_s_sqrt_s=0.0,
                       gyro_bias_initial_rad_s=0.0)
    imu = ImuModel(quiet, np.random.default_rng(0))
    phi, theta = math.radians(10), math.radians(5)
    d_phi, d_theta, d_psi = 0.2, -0.1, 0.5
    truth = TrueState(0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0), 0.0, d_psi, phi, theta,
                      d_phi, d_theta)
    # ω_b = φ̇ x̂ + R_x(φ)ᵀ (θ̇ ŷ + R_y(θ)ᵀ ψ̇ ẑ): each rate seen through the rotations after it
    c, s = math.cos(phi), math.sin(phi)
    rx_t = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    c, s = math.cos(theta), math.sin(theta)
    ry_t = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    expected = (np.array([d_phi, 0, 0])
                + rx_t @ (np.array([0, d_theta, 0]) + ry_t @ np.array([0, 0, d_psi])))
    assert np.allclose(imu.sample(truth).gyro_rad_s, expected, atol=1e-12)


def test_gyro_sees_the_roll_and_pitch_the_waves_give() -> None:
    from sim.environment import EnvironmentSpec
    from sim.world import SimBoards, World, WorldSpec

    w = World(WorldSpec(environment=EnvironmentSpec(wave_height_m=0.25,
                                                    wave_from_rad=math.radians(60))), seed=3)
    boat = w.add_boat(0, 0, 0.0)
    roll, pitch = [], []
    for _ in range(3000):  # 30 s; the IMU samples every step
        w.step()
        roll.append(boat.roll_rad)
        pitch.append(boat.pitch_rad)
    imu = SimBoards(boat).read().imu
    assert len(imu) == len(roll)
    gyro = np.array([s.gyro_rad_s for s in imu])
    for axis, angle in ((0, roll), (1, pitch)):
        true_rate = np.gradient(np.array(angle), w.spec.dt_s)  # the truth, differenced
        measured = gyro[:, axis]
        assert np.std(true_rate) > math.radians(3)  # the waves do rock her
        # left: white noise, bias and the yaw rate's share, against a rate of several °/s
        assert np.sqrt(np.mean((measured - true_rate)[1:-1] ** 2)) < 0.1 * np.std(true_rate)


def test_a_fix_describes_where_the_boat_was_one_latency_ago() -> None:
    from sim.environment import EnvironmentSpec
    from sim.world import SimBoards, World, WorldSpec

    exact = SensorSpec(gps_sigma_m=0.0, gps_white_m=0.0, gps_speed_sigma_m_s=0.0,
                       gps_satellites_sigma=0.0, gps_outage_rate_per_h=0.0, gps_latency_s=0.2)
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    boat = w.add_boat(0, 0, 0.0, sensors=exact)
    SimBoards(boat).command_thrusters(1.0, 0.6)  # a curving, accelerating track
    track = []
    for _ in range(2000):
        w.step()
        track.append((w.time_s, *boat.north_east_m))
    t, north, east = (np.array(v) for v in zip(*track, strict=True))
    fixes = SimBoards(boat).read().gps
    assert len(fixes) == 40
    lags = []
    for fix in fixes[1:]:
        assert fix.fix_time_s == pytest.approx(fix.time_s - 0.2)
        n, e = w.frame.to_ne_m(fix.lat_deg, fix.lon_deg)
        then = (np.interp(fix.fix_time_s, t, north), np.interp(fix.fix_time_s, t, east))
        assert math.hypot(n - then[0], e - then[1]) < 1e-3  # where she was 0.2 s before
        now = (np.interp(fix.time_s, t, north), np.interp(fix.time_s, t, east))
        lags.append(math.hypot(n - now[0], e - now[1]))
    speed = math.hypot(*boat.hull.body.velocity)
    assert np.mean(lags[-10:]) == pytest.approx(0.2 * speed, rel=0.1)  # behind her, now


def test_gps_drops_out_now_and_then_for_a_few_seconds() -> None:
    spec = SensorSpec(gps_outage_rate_per_h=30.0, gps_outage_mean_s=6.0)
    frame = LocalFrame(30.0, -96.0)
    hours, runs = 4, 4
    lengths: list[float] = []
    degraded = 0
    for seed in range(runs):
        gps = GpsModel(spec, frame, np.random.default_rng(seed))
        fixes = [gps.sample(AT_REST) for _ in range(round(hours * 3600 * spec.gps_rate_hz))]
        bad = np.array([f.fix_type < 3 for f in fixes], dtype=int)
        edges = np.diff(np.concatenate([[0], bad, [0]]))
        runs_fixes = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
        lengths.extend((runs_fixes / spec.gps_rate_hz).tolist())
        degraded += int(bad.sum())
        for f in fixes:
            assert (f.fix_type == 1) == (f.satellites < 3)  # no solution below 3 satellites
            assert (f.fix_type == 2) == (f.satellites == 3)
    expected_starts = spec.gps_outage_rate_per_h * hours * runs
    assert len(lengths) == pytest.approx(expected_starts, rel=0.2)  # Poisson: ±9 % at 1 σ
    assert np.mean(lengths) == pytest.approx(spec.gps_outage_mean_s, rel=0.2)
    assert degraded / (runs * hours * 3600 * spec.gps_rate_hz) < 0.1  # intermittent


def test_reported_quality_follows_the_true_error() -> None:
    spec = SensorSpec(gps_satellites_sigma=3.0, gps_satellites_tau_s=60.0,
                      gps_outage_rate_per_h=0.0)
    frame = LocalFrame(30.0, -96.0)
    rows = []
    for seed in range(6):
        gps = GpsModel(spec, frame, np.random.default_rng(seed))
        for _ in range(2 * 3600 * 2):
            fix = gps.sample(AT_REST)
            error_m = math.hypot(*frame.to_ne_m(fix.lat_deg, fix.lon_deg))
            rows.append((fix.satellites, fix.hdop, fix.eph_m, error_m))
    sats, hdop, eph, err = (np.array(v) for v in zip(*rows, strict=True))
    assert np.std(sats) > 2 and np.std(hdop) > 0.1  # the quality varies
    assert np.corrcoef(hdop, err**2)[0, 1] > 0.2  # and the error with it
    few, many = sats <= np.percentile(sats, 20), sats >= np.percentile(sats, 80)
    assert np.sqrt(np.mean(err[few] ** 2)) > 1.5 * np.sqrt(np.mean(err[many] ** 2))
    # eph is calibrated: the true horizontal rms error where the receiver says eph
    for group in (few, many):
        assert np.sqrt(np.mean(err[group] ** 2)) == pytest.approx(
            np.sqrt(np.mean(eph[group] ** 2)), rel=0.25)


def test_imu_noise_is_the_appendix_a_model_drawn_in_order() -> None:
    """Each sample: bias walks b += σ_b √dt w, then white noise, from 12 draws in turn."""
    spec = SensorSpec()
    imu = ImuModel(spec, np.random.default_rng(11))
    rng = np.random.default_rng(11)
    gyro_bias = rng.normal(0.0, spec.gyro_bias_initial_rad_s, 3)
    accel_bias = np.zeros(3)
    root_dt = math.sqrt(1.0 / spec.imu_rate_hz)
    truth = TrueState(0.0, 0.0, 0.0, (0.0, 0.0), (0.3, -0.2), 0.0, 0.1)
    for _ in range(300):
        w = rng.standard_normal(12)
        accel_bias = accel_bias + spec.accel_bias_walk_m_s2_sqrt_s * root_dt * w[0:3]
        gyro_bias = gyro_bias + spec.gyro_bias_walk_rad_s_sqrt_s * root_dt * w[3:6]
        expected_accel = (np.array([0.3, -0.2, -9.80665]) + accel_bias
                          + spec.accel_sigma_m_s2 * w[6:9])
        expected_gyro = np.array([0.0, 0.0, 0.1]) + gyro_bias + spec.gyro_sigma_rad_s * w[9:12]
        sample = imu.sample(truth)
        assert np.allclose(sample.accel_m_s2, expected_accel, rtol=0, atol=1e-12)
        assert np.allclose(sample.gyro_rad_s, expected_gyro, rtol=0, atol=1e-12)
    assert np.allclose(imu.accel_bias_m_s2, accel_bias, rtol=0, atol=1e-15)
    assert np.allclose(imu.gyro_bias_rad_s, gyro_bias, rtol=0, atol=1e-15)


def test_sitl_can_run_without_random_gps_outages() -> None:
    """`corral sim --gps-outages-per-h 0`: protocol tests at speed-up 0 must not have a
    command refused because their simulated hour happened to hold an outage."""
    from sim.cli import build_parser
    from sim.sitl import Sitl

    args = build_parser().parse_args(["--gps-outages-per-h", "0"])
    assert args.gps_outages_per_h == 0.0
    quiet = Sitl(2, [], gps_outages_per_h=args.gps_outages_per_h)
    default = Sitl(1, [])
    try:
        assert [b.sensor_spec.gps_outage_rate_per_h for b in quiet.world.boats] == [0.0, 0.0]
        assert default.world.boats[0].sensor_spec.gps_outage_rate_per_h == 2.0
        for _ in range(int(3600 / quiet.world.spec.dt_s / 10)):  # 6 simulated minutes
            quiet.world.step()
        assert all(b.gps.outage_left_s == 0.0 for b in quiet.world.boats)
    finally:
        quiet.runner.close()
        default.runner.close()


def test_corral_sim_gps_rtk_gives_every_boat_a_centimetre_receiver() -> None:
    """`corral sim --gps rtk`: the receivers' error, by ground truth, is centimetres (the
    standard class's is metres), and an outage-rate override still applies on top."""
    import math

    from sim.cli import build_parser
    from sim.sensors import GPS_CLASSES
    from sim.sitl import Sitl

    args = build_parser().parse_args(["--gps", "rtk", "--gps-outages-per-h", "0"])
    rtk = Sitl(2, [], gps_outages_per_h=args.gps_outages_per_h, gps_spec=GPS_CLASSES[args.gps])
    try:
        assert all(b.sensor_spec.gps_sigma_m == 0.05 for b in rtk.world.boats)
        assert all(b.sensor_spec.gps_outage_rate_per_h == 0.0 for b in rtk.world.boats)
        for _ in range(int(30 / rtk.world.spec.dt_s)):
            rtk.world.step()
        assert all(math.hypot(*b.gps.error_ne_m) < 0.25 for b in rtk.world.boats)  # 5 σ
    finally:
        rtk.runner.close()
