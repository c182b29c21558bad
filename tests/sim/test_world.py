from __future__ import annotations

import math

import numpy as np
import pytest

from sim.environment import EnvironmentSpec, Waves
from sim.hydrodynamics import HullSpec
from sim.world import SimBoards, World, WorldSpec


def run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / world.spec.dt_s)):
        world.step()


def test_same_seed_gives_the_same_trajectory_bit_for_bit() -> None:
    def trajectory(seed: int) -> list[tuple[float, ...]]:
        w = World(seed=seed)
        boat = w.add_boat(0, 0, 0.3)
        SimBoards(boat).command_thrusters(0.8, 0.5)
        out = []
        for _ in range(500):
            w.step()
            out.append((*boat.hull.body.position, boat.hull.body.angle))
        frame = SimBoards(boat).read()
        out.append(tuple(f.lat_deg for f in frame.gps))
        return out

    assert trajectory(5) == trajectory(5)
    assert trajectory(5)[-1] != trajectory(6)[-1]  # the GPS noise follows the seed


def test_with_thrusters_off_a_boat_drifts_at_the_current() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec(0.3, math.radians(135))), seed=1)
    boat = w.add_boat(0, 0, 1.0)
    run(w, 60.0)
    vx, vy = boat.hull.body.velocity
    c = 0.3 / math.sqrt(2)
    assert math.isclose(vx, c, abs_tol=0.005) and math.isclose(vy, -c, abs_tol=0.005)


def test_top_speed_matches_the_data_sheet() -> None:
    spec = HullSpec()
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    boat = w.add_boat(0, 0, 0.0)
    SimBoards(boat).command_thrusters(1.0, 1.0)
    run(w, 40.0)
    # 2 T_max = X_u u + X_uu u^2 at steady state
    t = 2 * spec.max_thrust_ahead_n
    expected = (-spec.surge_lin + math.sqrt(spec.surge_lin**2 + 4 * spec.surge_quad * t)) / (
        2 * spec.surge_quad)
    assert math.isclose(boat.hull.body.velocity.length, expected, rel_tol=0.01)
    assert abs(boat.hull.heading_rad) < 1e-6 or abs(boat.hull.heading_rad - 2 * math.pi) < 1e-6


def test_more_port_thrust_turns_to_starboard() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    boat = w.add_boat(0, 0, 0.0)
    SimBoards(boat).command_thrusters(0.8, 0.2)
    run(w, 2.0)
    assert boat.hull.yaw_rate_rad_s > 0
    assert 0 < boat.hull.heading_rad < math.pi


def test_sensors_report_at_the_papers_rates() -> None:
    w = World(seed=2)
    boat = w.add_boat(0, 0, 0.0)
    run(w, 10.0)
    frame = SimBoards(boat).read()
    assert len(frame.gps) == 20 and len(frame.compass) == 40 and len(frame.imu) == 1000
    accel_z = np.mean([s.accel_m_s2[2] for s in frame.imu])
    assert math.isclose(accel_z, -9.80665, abs_tol=0.02)  # gravity, z down


def test_gps_error_is_metre_level() -> None:
    w = World(WorldSpec(environment=EnvironmentSpec()), seed=3)
    boat = w.add_boat(0, 0, 0.0)
    run(w, 600.0)
    fixes = SimBoards(boat).read().gps
    err = [math.hypot(*w.frame.to_ne_m(f.lat_deg, f.lon_deg)) for f in fixes]
    assert 0.2 < float(np.sqrt(np.mean(np.square(err)))) < 3.0


# ------------------------------------------------------------------ waves
def box_loads_by_quadrature(waves: Waves, east: float, north: float, angle: float,
                            length: float, beam: float, mass: float,
                            t: float) -> tuple[float, float, float, float, float]:
    """X, Y, N of a thin box from −(m g / A) ∇η summed over a grid on its footprint, and
    the least-squares plane through η there (slopes along x and y)."""
    nx, ny = 120, 60
    x = (np.arange(nx) + 0.5) / nx * length - length / 2
    y = (np.arange(ny) + 0.5) / ny * beam - beam / 2
    xx, yy = (g.ravel() for g in np.meshgrid(x, y))
    c, s = math.cos(angle), math.sin(angle)
    e, n = east + xx * c + yy * s, north + xx * s - yy * c  # Hull.to_world
    eta, d_e, d_n = waves.elevation_and_slope(e, n, t)
    fx, fy = -(d_e * c + d_n * s), -(d_e * s - d_n * c)  # −∇η in the body frame
    g_m = mass * 9.80665 / xx.size
    fit = np.linalg.lstsq(np.stack([np.ones_like(xx), xx, yy], axis=1), eta, rcond=None)[0]
    return (g_m * fx.sum(), g_m * fy.sum(), g_m * (xx * fy - yy * fx).sum(), fit[1], fit[2])


def test_wave_loads_are_the_pressure_integrated_over_the_hull() -> None:
    waves = Waves(EnvironmentSpec(wave_height_m=0.3, wave_peak_period_s=1.5,
                                  wave_spread_rad=math.pi), np.random.default_rng(3))
    for t, angle in [(1.0, 0.3), (7.3, 2.0), (20.0, -1.2)]:
        x, y, n, slope_x, slope_y = box_loads_by_quadrature(waves, 2.0, -1.0, angle, 1.0,
                                                            0.5, 15.0, t)
        one = np.ones(1)
        loads = waves.hull_loads(2.0 * one, -1.0 * one, np.zeros((1, 2)), angle * one,
                                 0 * one, one, 0.5 * one, 1e-6 * one, 15.0 * one, t)
        scale = math.hypot(x, y)
        assert abs(loads.force_x_n[0] - x) < 0.01 * scale
        assert abs(loads.force_y_n[0] - y) < 0.01 * scale
        assert loads.moment_n_nm[0] == pytest.approx(n, rel=0.02, abs=0.002 * scale)
        assert loads.pitch_rad[0] == pytest.approx(math.atan(slope_x), rel=0.01, abs=1e-4)
        assert loads.roll_rad[0] == pytest.approx(-math.atan(slope_y), rel=0.01, abs=1e-4)


def pm_spectrum(omega: np.ndarray, hs_m: float, omega_peak: float) -> np.ndarray:
    """The ITTC two-parameter spectrum, written out again from the textbook."""
    return 5 / 16 * hs_m**2 * omega_peak**4 / omega**5 * np.exp(-5 / 4 * (omega_peak / omega)**4)


@pytest.mark.parametrize("hs_m", [0.08, 0.25, 1.0])
def test_head_sea_surge_force_has_the_rms_the_spectrum_gives(hs_m: float) -> None:
    """σ_X² = ∫ (m g k D(k) sinc(kL/2))² S(ω) dω for a long-crested sea on the bow."""
    spec = EnvironmentSpec(wave_height_m=hs_m, wave_spread_rad=0.0, wave_from_rad=0.0)
    waves = Waves(spec, np.random.default_rng(11))
    mass, length, beam = 15.0, 1.0, 0.5
    draft = mass / (1000.0 * length * beam)
    one = np.ones(1)
    forces = [waves.hull_loads(0 * one, 0 * one, np.zeros((1, 2)), math.pi / 2 * one, 0 * one,
                               length * one, beam * one, draft * one, mass * one, t).force_x_n[0]
              for t in np.arange(0.0, 600.0, 0.05)]
    omega_peak = (0.8 * 3.11 / hs_m**2) ** 0.25
    omega = np.linspace(0.5 * omega_peak, 16.0, 20_000)
    k = omega**2 / 9.80665
    gain = mass * 9.80665 * k * (1 - np.exp(-k * draft)) / (k * draft) * np.sinc(k * length / 2
                                                                                 / np.pi)
    expected = math.sqrt(np.trapezoid(gain**2 * pm_spectrum(omega, hs_m, omega_peak), omega))
    assert float(np.std(forces)) == pytest.approx(expected, rel=0.08)


def wave_response(env: EnvironmentSpec, seed: int, seconds: float = 120.0,
                  heading_rad: float = 0.8) -> tuple[float, float, float]:
    """RMS wave force (N), roll and pitch (rad) on a free boat."""
    w = World(WorldSpec(environment=env), seed=seed)
    boat = w.add_boat(0, 0, heading_rad)
    force, roll, pitch = [], [], []
    for _ in range(round(seconds / w.spec.dt_s)):
        w.step()
        force.append(math.hypot(boat.wave_tau[0], boat.wave_tau[1]))
        roll.append(boat.roll_rad)
        pitch.append(boat.pitch_rad)
    return tuple(float(np.sqrt(np.mean(np.square(v)))) for v in (force, roll, pitch))


def test_wave_force_roll_and_pitch_scale_with_the_wave_height() -> None:
    """The same sea, four times higher: linear waves give ×4 on every response. The boat
    lies beam-on to the waves, where their yaw moment holds her, so her heading stays."""
    low = wave_response(EnvironmentSpec(wave_height_m=0.08, wave_peak_period_s=2.0), seed=1,
                        seconds=60.0, heading_rad=math.pi / 2)
    high = wave_response(EnvironmentSpec(wave_height_m=0.32, wave_peak_period_s=2.0), seed=1,
                         seconds=60.0, heading_rad=math.pi / 2)
    for lo, hi in zip(low, high, strict=True):
        assert hi / lo == pytest.approx(4.0, rel=0.25)


def test_river_waves_push_less_than_a_thruster_and_a_metre_sea_more() -> None:
    from sim.scenarios import SCENARIOS

    river = wave_response(SCENARIOS["river"].environment, seed=1)
    metre = wave_response(EnvironmentSpec(wave_height_m=1.0), seed=1)
    thrust = HullSpec().max_thrust_ahead_n
    # m g ∇η at the centre gave ~11.5 N in every sea; averaged over the hull, river chop
    # gives 5-7 N rms at 0.7-2 Hz: a couple of centimetres of surge and sway.
    assert river[0] < 0.7 * thrust
    assert metre[0] > 1.5 * river[0] and metre[1] > 1.5 * river[1]


def test_the_sea_does_not_repeat_within_ten_minutes() -> None:
    from sim.scenarios import SCENARIOS

    for name in ("river", "choppy"):
        waves = Waves(SCENARIOS[name].environment, np.random.default_rng(4))
        dt = 0.05
        eta = np.array([waves.elevation_and_slope(np.zeros(1), np.zeros(1), t)[0][0]
                        for t in np.arange(0.0, 600.0, dt)])
        eta = eta - eta.mean()
        n = eta.size
        spectrum = np.fft.rfft(eta, 2 * n)
        acf = np.fft.irfft(spectrum * np.conj(spectrum))[:n] / np.arange(n, 0, -1)
        acf /= acf[0]
        lags = slice(round(5.0 / dt), round(300.0 / dt))
        assert np.max(np.abs(acf[lags])) < 0.45  # 12 evenly spaced ones: 1.0 at 156 s
