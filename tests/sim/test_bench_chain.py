"""`corral bench --chain`'s sizing and options (the runs themselves are minutes each: the
figures are in the README)."""

from __future__ import annotations

import pytest

from sim import bench, bench_chain


def test_sixteen_boats_get_a_minute_a_dock_where_four_keep_their_five_minutes() -> None:
    # The docks run one after another: 60 wall s a boat, never under 300 s.
    assert bench_chain.form_timeout_s(4) == 300.0
    assert bench_chain.form_timeout_s(8) == 480.0
    assert bench_chain.form_timeout_s(16) == 960.0


def test_one_fleet_size_runs_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    asked: list[tuple] = []
    monkeypatch.setattr(bench_chain, "run", lambda runs, fleets: asked.append((runs, fleets)))
    assert bench.main(["--chain", "--chain-fleets", "8,16", "--chain-runs", "2"]) == 0
    assert bench.main(["--chain"]) == 0
    assert asked == [(2, (8, 16)), (1, (4, 8, 16))]


def test_a_fleet_the_planner_cannot_take_is_refused_before_anything_runs() -> None:
    with pytest.raises(SystemExit):
        bench.main(["--chain", "--chain-fleets", "1,8"])
