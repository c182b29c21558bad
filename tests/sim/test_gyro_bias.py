"""The gyro bias estimates against the simulator's true biases (`companion.gyro_bias`)."""

from __future__ import annotations

import math

import numpy as np

from companion.gyro_bias import GyroBiasReference
from params import ParamStore
from params.catalog import all_params
from sim.scenarios import SCENARIOS
from tests.sim.test_autopilot_at_sea import AtSea

SETTLE_S = 60.0
"""The time the issue asks for: the estimates are within the bounds below from a minute
after the start on (measured: within 1.5 mrad/s of every axis's true bias by then)."""


def test_gyro_bias_estimates_follow_the_simulated_biases_in_the_river() -> None:
    """Two seeds of a river leg, the estimate against `ImuModel.gyro_bias_rad_s` every 2 s
    from `SETTLE_S` to three minutes.

    The simulated part's bias walks 0.01 °/s/√s (0.17 mrad/s in one second, 1.4 in a
    minute) from 0.87 mrad/s at the start, so no estimate can stand still; what it can
    reach is set by the walk against its references (the module's notes). Measured
    (river, seeds 1-3), RMS error roll / pitch / yaw: 1.44 / 0.71 / 0.81 mrad/s; the
    filter alone, before the references: 2.67 / 1.68 / 1.90 (of the biases' own size).
    Bounds: 2.0 / 1.2 / 1.3 mrad/s, which the filter alone fails on every axis.
    """
    errors = []
    for seed in (1, 2):
        sea = AtSea(SCENARIOS["river"].environment, seed=seed)
        sea.run(4.0)
        lat, lon = sea.world.frame.to_lat_lon(300.0, 20.0)
        assert sea.ap.arm().accepted and sea.ap.go_to(lat, lon).accepted
        sea.run(SETTLE_S)
        for _ in range(60):
            sea.run(2.0)
            errors.append(np.array(sea.ap.disturbance.gyro_bias_rad_s)
                          - sea.boat.imu.gyro_bias_rad_s)
    rms = np.sqrt(np.mean(np.array(errors) ** 2, axis=0))
    assert np.all(rms < [0.0020, 0.0012, 0.0013]), rms


def test_reference_finds_a_steady_bias_from_the_compass_and_the_rest_attitude() -> None:
    """A hand-made case: a hull at rest that yaws at a steady 0.1 rad/s, with biases of
    (+3, −2, +4) mrad/s and no noise. After 60 s yaw's is found within 0.2 mrad/s (the
    compass: 240 readings of 1°); roll's and pitch's within 0.5 (measured 0.37 and 0.25:
    30 readings of the rest attitude, each trusted only to the waves' 0.1 rad)."""
    params = ParamStore(all_params(), None)
    ref = GyroBiasReference(params, 0.0035, 0.0002, 0.002)
    bias = (0.003, -0.002, 0.004)
    ref.start(0.0)
    heading = 1.0
    for k in range(1, 6001):
        t = k * 0.01
        ref.gyro(t, (bias[0], bias[1], 0.1 + bias[2]))
        if k % 25 == 0:
            ref.compass(t, (heading + 0.1 * t) % (2 * math.pi))
    error = np.abs(np.array(ref.bias_rad_s) - bias)
    assert np.all(error < [0.0005, 0.0005, 0.0002]), error
