"""SARSA(λ) with exploration guidance (Algorithm 1, Table 1), checked by hand."""

import math
from pathlib import Path

import numpy as np
import pytest

from companion.docking.sarsa import (
    QTableError,
    SarsaConfig,
    SarsaLambda,
    format_table,
    initial_table,
    load_table,
    parse_table,
    reset_table,
    reward,
    save_table,
)

PAPER = SarsaConfig()


def learner(cfg: SarsaConfig = PAPER, seed: int = 0, q=None) -> SarsaLambda:
    return SarsaLambda(cfg, np.random.default_rng(seed), q)


def test_states_are_fifty_bins_of_eight_pixels():
    L = learner()
    assert [L.state(x) for x in (-200, -192.01, -192, -8, -0.01, 0, 7.99, 8, 199.99, 200)] == \
        [0, 0, 1, 24, 24, 25, 25, 26, 49, 49]
    assert L.state(-320) == 0 and L.state(320) == 49  # outside: the end bins


def test_actions_span_plus_minus_one():
    a = learner().actions
    assert len(a) == 50 and a[0] == -1.0 and a[-1] == 1.0
    assert a[1] - a[0] == pytest.approx(2 / 49)


def test_reward_of_table_1():
    assert reward(10.0, PAPER) == 50.0 and reward(-10.0, PAPER) == 50.0
    assert reward(None, PAPER) == -5.0
    assert reward(100.0, PAPER) == pytest.approx(-0.5)  # −|error| / X, X = 200 px
    assert reward(-200.0, PAPER) == pytest.approx(-1.0)


def test_initial_table_is_a_gaussian_on_the_diagonal():
    H = initial_table(PAPER)
    assert H.shape == (50, 50)
    assert list(H.argmax(axis=1)) == list(range(50))
    peak = 1 / (5 * math.sqrt(2 * math.pi))  # a density with σ_h = 5
    assert H[20, 20] == pytest.approx(peak)
    assert H[20, 25] == pytest.approx(peak * math.exp(-0.5))  # one σ_h away
    assert H[20, 15] == pytest.approx(peak * math.exp(-0.5))
    assert H[0, 0] == pytest.approx(peak)  # not renormalised at the edges


def test_greedy_selection_without_exploration():
    L = learner(SarsaConfig(epsilon=0.0))
    assert [L.select(s) for s in range(50)] == list(range(50))


def test_exploration_stays_within_sigma_e_of_the_greedy_action():
    L = learner(SarsaConfig(epsilon=1.0), seed=3)
    picks = [L.select(30) for _ in range(4000)]
    assert min(picks) == 10 and max(picks) == 49  # 30 ± 20, cut at the last index
    picks = [L.select(25) for _ in range(4000)]
    assert min(picks) == 5 and max(picks) == 45
    counts = np.bincount(picks, minlength=50)[5:46]
    assert counts.min() > 4000 / 41 * 0.6  # uniform over the band


def test_exploration_probability():
    L = learner(SarsaConfig(epsilon=0.25), seed=5)
    explored = np.mean([L.select(25) != 25 for _ in range(20000)])
    # a guided exploration picks the greedy action itself 1 time in 41
    assert explored == pytest.approx(0.25 * 40 / 41, abs=0.01)


def test_three_state_chain_by_hand():
    """s0 → s1 → s2 → end, rewards 1, −1, 2, always action 0, from Q = 0.

    α = 0.5, γ = 0.9, λ = 0.5, so traces decay by γλ = 0.45 each step:
      step 1: δ = 1 + 0.9·0 − 0 = 1;     Q[0,0] = 0.5;                     e[0,0] = 0.45
      step 2: δ = −1 + 0.9·0 − 0 = −1;   Q[0,0] = 0.5 − 0.5·0.45 = 0.275,  Q[1,0] = −0.5
                                         e[0,0] = 0.2025, e[1,0] = 0.45
      step 3 (terminal): δ = 2 − 0 = 2;  Q[0,0] = 0.275 + 0.5·2·0.2025 = 0.4775
                                         Q[1,0] = −0.5 + 0.5·2·0.45 = −0.05, Q[2,0] = 1
    """
    cfg = SarsaConfig(n_states=3, n_actions=2, alpha=0.5, gamma=0.9, lam=0.5, epsilon=0.0)
    L = learner(cfg, q=np.zeros((3, 2)))
    a = L.begin_episode(0)
    assert a == 0  # ties go to the lowest index
    a = L.update(0, a, 1.0, 1)
    assert a == 0
    np.testing.assert_allclose(L.q, [[0.5, 0], [0, 0], [0, 0]])
    a = L.update(1, a, -1.0, 2)
    np.testing.assert_allclose(L.q, [[0.275, 0], [-0.5, 0], [0, 0]])
    assert L.update(2, a, 2.0, None) is None
    np.testing.assert_allclose(L.q, [[0.4775, 0], [-0.05, 0], [1.0, 0]])
    # a new episode clears the traces: a terminal step in s2 now touches only Q[2,0]
    L.begin_episode(2)
    L.update(2, 0, 0.0, None)
    np.testing.assert_allclose(L.q, [[0.4775, 0], [-0.05, 0], [0.5, 0]])


def test_bootstraps_from_the_next_action_taken():
    """SARSA, not Q-learning: δ uses Q(s′, a′) for the a′ it picks (here greedy = 1)."""
    cfg = SarsaConfig(n_states=2, n_actions=2, alpha=1.0, gamma=0.5, lam=0.0, epsilon=0.0)
    L = learner(cfg, q=np.array([[0.0, 0.0], [2.0, 4.0]]))
    L.begin_episode(0)
    assert L.update(0, 0, 1.0, 1) == 1
    assert L.q[0, 0] == pytest.approx(1.0 + 0.5 * 4.0)


def test_same_seed_same_learning():
    def run(seed):
        L = learner(SarsaConfig(epsilon=0.5), seed)
        s, a = 10, L.begin_episode(10)
        for k in range(200):
            s2 = (s + a) % 50
            a = L.update(s, a, -float(k % 7), s2)
            s = s2
        return L.q
    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_table_file_round_trip(tmp_path: Path):
    q = np.random.default_rng(1).normal(0, 100, (50, 50))
    path = tmp_path / "q.txt"
    save_table(path, q)
    loaded, notices = load_table(path, PAPER)
    np.testing.assert_array_equal(loaded, q)  # repr() round-trips every float
    assert notices == []
    assert path.read_text().splitlines()[0] == "# corral sarsa q-table v1 states=50 actions=50"


def test_missing_file_gives_h(tmp_path: Path):
    q, notices = load_table(tmp_path / "none.txt", PAPER)
    np.testing.assert_array_equal(q, initial_table(PAPER))
    assert notices == []


def test_bad_line_is_named_and_the_backup_loaded(tmp_path: Path):
    path = tmp_path / "q.txt"
    first = np.full((50, 50), 1.5)
    save_table(path, first)
    save_table(path, np.full((50, 50), 2.5))  # the first becomes q.txt.bak
    lines = path.read_text().splitlines()
    lines[3] = lines[3].replace("2.5", "2.5x", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(QTableError, match=r"q\.txt:4: "):
        parse_table(path, path.read_bytes())
    q, notices = load_table(path, PAPER)
    np.testing.assert_array_equal(q, first)
    assert any(":4:" in n.text for n in notices)
    assert (tmp_path / "q.txt.bad-1").exists()  # the bad file is kept, not overwritten


@pytest.mark.parametrize("text, line", [
    ("garbage\n", 1),
    ("# corral sarsa q-table v1 states=2 actions=2\n1 2\n", 3),  # cut short
    ("# corral sarsa q-table v1 states=2 actions=2\n1 2\n1 2 3\n", 3),
    ("# corral sarsa q-table v1 states=2 actions=2\n1 2\nnan 1\n", 3),
    ("# corral sarsa q-table v1 states=two actions=2\n", 1),
])
def test_bad_files_name_their_line(tmp_path: Path, text: str, line: int):
    with pytest.raises(QTableError, match=rf"q\.txt:{line}: "):
        parse_table(tmp_path / "q.txt", text.encode())


def test_shape_change_starts_from_h(tmp_path: Path):
    path = tmp_path / "q.txt"
    path.write_bytes(format_table(np.zeros((3, 2))))
    q, notices = load_table(path, PAPER)
    np.testing.assert_array_equal(q, initial_table(PAPER))
    assert "3×2" in notices[0].text


def test_reset_writes_h_and_keeps_the_old_table(tmp_path: Path):
    path = tmp_path / "q.txt"
    save_table(path, np.zeros((50, 50)))
    reset_table(path, PAPER)
    np.testing.assert_array_equal(load_table(path, PAPER)[0], initial_table(PAPER))
    np.testing.assert_array_equal(parse_table(path, (tmp_path / "q.txt.bak").read_bytes()),
                                  np.zeros((50, 50)))
