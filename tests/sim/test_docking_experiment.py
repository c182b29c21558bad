"""The docking grid: real docks in SITL (boats, cameras, vision, DOCK mode, contact
sensor), run through the executor seam, locally or on a Dask cluster, written as tables
and figures. Truth: the simulator's contact sensor and the renderer's own record of
where it drew the partner; the oscillation measure by hand."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from companion.docking.dock_mode import LAW_PID, LAW_SARSA
from companion.docking.sarsa import SarsaConfig, initial_table, parse_table
from sim import docking_experiment as dx
from sim import experiment_cli
from sim.docking_trial import TrialSpec, oscillation_amplitude, run_trial


def test_oscillation_amplitude_is_half_the_mean_swing_between_turns() -> None:
    t = np.arange(0, 10, 0.1)
    assert oscillation_amplitude(list(30 * np.sin(2 * np.pi * 0.5 * t))) == pytest.approx(
        30, abs=1.0)  # sampled 10 per period: the peaks are within 2 % of 30
    assert oscillation_amplitude(list(np.linspace(-200, 0, 50))) == 0.0  # a ramp never turns
    jitter = np.random.default_rng(0).uniform(-2, 2, 100)
    assert oscillation_amplitude(list(jitter)) == 0.0  # within the 5 px hysteresis
    assert oscillation_amplitude([0, 40, -40, 40, -40]) == pytest.approx(40)


def test_a_sarsa_dock_learns_into_the_boats_state_dir_and_a_frozen_one_does_not(
        tmp_path: Path) -> None:
    learned = run_trial(TrialSpec(LAW_SARSA, False, "noisy", 5), state_dir=tmp_path)
    assert learned.success and learned.time_s is not None
    path = tmp_path / "boat-1" / "dock_q.txt"
    table = parse_table(path, path.read_bytes())
    assert np.array_equal(table, np.array(learned.q_table))
    assert not np.array_equal(table, initial_table(SarsaConfig()))
    before = path.read_bytes()
    frozen = run_trial(TrialSpec(LAW_SARSA, False, "noisy", 6, (("DOCK_RL_LEARN", 0),)),
                       state_dir=tmp_path)
    assert frozen.success
    assert path.read_bytes() == before
    assert np.array_equal(np.array(frozen.q_table), table)


def test_the_grid_on_a_dask_cluster_gives_the_same_trials_as_this_process() -> None:
    distributed = pytest.importorskip("distributed")
    cell = dx.Cell(LAW_SARSA, True, "river")
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        executor = dx.make_executor(1, cluster.scheduler_address)
        done: list[int] = []
        try:
            on_dask = dx.run_grid([cell], 2, 2, 11, executor, on_done=done.append)[cell]
        finally:
            executor.shutdown()
    assert done == [2]  # one chain of two trials
    first, second = (TrialSpec(LAW_SARSA, True, "river", 11 + k) for k in range(2))
    alone = [run_trial(first), run_trial(second)]  # here, in this process, each from H
    for r in on_dask:
        assert r.success and r.time_s is not None and 1.0 < r.time_s < 30.0
    # the same trial gives the same dock wherever it runs
    assert (on_dask[0].time_s, on_dask[0].q_table) == (alone[0].time_s, alone[0].q_table)
    # the chain carried the table: from H, the second trial ends elsewhere
    assert on_dask[1].q_table != alone[1].q_table


def test_the_cli_writes_the_table_as_markdown_json_csv_and_the_figures(tmp_path: Path) -> None:
    out = tmp_path / "grid"
    assert experiment_cli.main(["docking", "--trials", "1", "--scenario", "noisy",
                                "--jobs", "1", "--out", str(out)]) == 0
    data = json.loads((out / "docking.json").read_text())
    assert len(data["cells"]) == 4 and len(data["trials"]) == 4
    assert {(c["law"], c["rejection"]) for c in data["cells"]} == {
        ("PID", "off"), ("PID", "on"), ("SARSA", "off"), ("SARSA", "on")}
    for cell, trial in zip(data["cells"], data["trials"], strict=True):
        assert cell["success_rate"] == (1.0 if trial["success"] else 0.0)
        assert (cell["q_variance"] is None) == (cell["law"] == "PID")
    with (out / "docking.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["law"] for r in rows] == [c["law"] for c in data["cells"]]
    md = (out / "docking.md").read_text().splitlines()
    assert len(md) == 2 + 4 and md[2].startswith("| PID | off | noisy | 1 |")
    for name in ("fig12_q_values", "fig13_noisy", "fig15_river", "docking_time_over_trials"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert LAW_PID in dx.LAW_NAMES
