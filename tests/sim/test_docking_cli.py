"""`corral dock`: the Q table carries over between runs, and reset forgets it."""

from pathlib import Path

import numpy as np

from companion.cli import main
from companion.docking.sarsa import SarsaConfig, initial_table, parse_table


def table(path: Path) -> np.ndarray:
    return parse_table(path, path.read_bytes())


def test_training_continues_from_the_saved_table_and_reset_forgets(tmp_path: Path, capsys):
    q = tmp_path / "q.txt"
    assert main(["dock", "train", "--q", str(q), "--episodes", "5", "--yaw-bias", "0.2"]) == 0
    first = table(q)
    assert not np.array_equal(first, initial_table(SarsaConfig()))
    assert main(["dock", "train", "--q", str(q), "--episodes", "5", "--yaw-bias", "0.2"]) == 0
    out = capsys.readouterr().out.splitlines()
    # the second run's "before" is the first run's "after": it started from the saved table
    after_1 = out[0].split("-> ")[1].split(";")[0]
    before_2 = out[1].split("greedy return ")[1].split(" ->")[0]
    assert after_1 == before_2
    np.testing.assert_array_equal(table(tmp_path / "q.txt.bak"), first)
    assert main(["dock", "reset", "--q", str(q)]) == 0
    np.testing.assert_array_equal(table(q), initial_table(SarsaConfig()))


def test_a_bad_table_is_set_aside_and_training_starts_from_h(tmp_path: Path, capsys):
    q = tmp_path / "q.txt"
    q.write_text("# corral sarsa q-table v1 states=50 actions=50\n1 2 3\n")
    assert main(["dock", "train", "--q", str(q), "--episodes", "1"]) == 0
    out = capsys.readouterr().out
    assert "q.txt:3:" in out and "q.txt.bad-1" in out
    assert (tmp_path / "q.txt.bad-1").read_text().endswith("1 2 3\n")
