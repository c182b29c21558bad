"""SARSA(λ) as loop A's servo: the command, the on-line step, the table kept between docks.

Judged by hand calculations from Algorithm 1 and Table 1 and by reading the written
file back with the Q-table parser.
"""

from pathlib import Path

import numpy as np
import pytest

from companion.docking.ibvs import IbvsGains
from companion.docking.sarsa import SarsaConfig, initial_table, parse_table
from companion.docking.sarsa_servo import DockLearning, SarsaServo
from params import ParamStore
from params.catalog import all_params

GAINS = IbvsGains(gain_1_s=0.5, standoff_m=0.6, heading_horizon_s=1.0, max_speed_m_s=1.0)


def params(**values: float) -> ParamStore:
    p = ParamStore(all_params(), None)
    for k, v in values.items():
        p.set(k, v)
    return p


def test_the_untrained_servo_is_the_diagonal_law_and_the_depth_law() -> None:
    servo = SarsaServo(params(DOCK_RL_LEARN=0), GAINS, DockLearning())
    cmd = servo.update(100.0, 2.6, capture_s=1.0)
    # 100 px: bin floor((100 + 200) / 400 · 50) = 37; H's peak is action 37 of 50 over [−1, 1]
    a = -1 + 37 * 2 / 49
    assert cmd.yaw_rate_rad_s == pytest.approx(a * 0.66)
    assert cmd.surge_m_s == pytest.approx(0.5 * (2.6 - 0.6))  # u = λ (Z − Z_d)
    assert servo.update(-250.0, 0.7, capture_s=1.1).yaw_rate_rad_s == pytest.approx(-0.66)


def test_one_on_line_step_is_algorithm_1_with_table_1s_reward() -> None:
    p = params(DOCK_RL_EPS=0.0)  # greedy, so a′ is H's peak: the step is fixed by hand
    servo = SarsaServo(p, GAINS, DockLearning())
    q0 = initial_table(SarsaConfig.from_params(p))
    servo.update(100.0, 3.0, 1.0)  # s = 37, a = 37
    servo.update(-60.0, 2.9, 1.1)  # s′ = floor(140 / 8) = 17, a′ = 17, r = −60 / 200
    delta = -60 / 200 + 0.9 * q0[17, 17] - q0[37, 37]
    assert servo.learner.q[37, 37] == pytest.approx(q0[37, 37] + 0.1 * delta)
    changed = np.argwhere(servo.learner.q != q0)
    assert changed.tolist() == [[37, 37]]  # only the visited pair (its trace was 1)
    # the same report again (no new capture) is not a step
    servo.update(-60.0, 2.9, 1.1)
    assert servo.steps == 2


def test_a_break_is_a_terminal_step_rewarded_minus_5() -> None:
    p = params(DOCK_RL_EPS=0.0)
    servo = SarsaServo(p, GAINS, DockLearning())
    q0 = initial_table(SarsaConfig.from_params(p))
    servo.update(0.0, 3.0, 1.0)  # s = 25, a = 25
    servo.lost()
    assert servo.learner.q[25, 25] == pytest.approx(q0[25, 25] + 0.1 * (-5 - q0[25, 25]))


def test_the_table_is_written_at_the_end_of_a_dock_and_the_next_starts_from_it(
        tmp_path: Path) -> None:
    path = tmp_path / "dock_q.txt"
    store = DockLearning(path, np.random.default_rng(1))
    servo = SarsaServo(params(), GAINS, store)
    for k, e in enumerate((150.0, 90.0, 40.0, 5.0, -3.0)):
        servo.update(e, 3.0 - 0.2 * k, 0.1 * k)
    servo.finish(contact=True)
    on_disk = parse_table(path, path.read_bytes())
    assert np.array_equal(on_disk, servo.learner.q)
    assert not np.array_equal(on_disk, initial_table(SarsaConfig()))
    # a fresh boat (new store, same file) starts from what was learned
    again = SarsaServo(params(), GAINS, DockLearning(path))
    assert np.array_equal(again.learner.q, on_disk)


def test_frozen_the_servo_flies_the_stored_table_and_writes_nothing(tmp_path: Path) -> None:
    path = tmp_path / "dock_q.txt"
    learned = initial_table(SarsaConfig())
    learned[25] = 0.0
    learned[25, 40] = 1.0  # a table that turns hard to starboard when centred
    DockLearning(path).save(learned)
    before = path.read_bytes()
    servo = SarsaServo(params(DOCK_RL_LEARN=0), GAINS, DockLearning(path))
    cmd = servo.update(0.0, 3.0, 1.0)
    assert cmd.yaw_rate_rad_s == pytest.approx((-1 + 40 * 2 / 49) * 0.66)
    servo.update(50.0, 2.8, 1.1)
    servo.finish(contact=True)
    assert path.read_bytes() == before
    assert np.array_equal(servo.learner.q, learned)


def test_a_bad_table_file_is_set_aside_and_the_servo_starts_from_h(tmp_path: Path) -> None:
    path = tmp_path / "dock_q.txt"
    path.write_text("not a table\n")
    servo = SarsaServo(params(), GAINS, DockLearning(path))
    assert np.array_equal(servo.learner.q, initial_table(SarsaConfig()))
    assert any(p.name.startswith("dock_q.txt") and p != path for p in tmp_path.iterdir())
