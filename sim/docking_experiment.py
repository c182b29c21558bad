"""`corral experiment docking`: the paper's docking comparison as a seeded grid.

Cells: law {PID, SARSA(λ)} × disturbance rejection {off, on} (DIST_ENABLE) × sea
{`noisy`: calm water, σ = 20 px image noise (the paper's ground-vehicle case, Fig.
12–13), `river` (its Fig. 15)}. Each cell runs N trials (`sim.docking_trial`: the whole
stack, from 4 m, partner drifting freely).

* **Paired starts.** Trial k of every cell has seed `seed + k`: the same start pose,
  partner drift and sea in each cell, so cells differ only by their controller.
* **Chains.** The trials of a cell run in chains of `chain` trials, one after another on
  one learner, each starting from the table the last one left (the paper: its trials
  improve over time, DR1 → DR3); each chain starts from H. Trial k is trial k mod
  `chain` of its chain; PID cells run the same chains, learning nothing. A chain is
  one job, so the grid is as deterministic as its trials, whatever runs the jobs.
* **One executor seam.** Jobs go to a `concurrent.futures.Executor`: a local
  `ProcessPoolExecutor` by default, or a Dask cluster's (`dask.distributed.Client(
  address).get_executor()`), the same code either way.

Figures per cell: success rate; docking time (command to first hull contact) median
and p90 over the successes; RMS true centroid error and oscillation amplitude
(`docking_trial.oscillation_amplitude`), means over trials; Q-value variance, the
variance over a trial of Q(s, a) of the actions taken (the paper's Fig. 12 measure),
mean over trials (SARSA only); the hulls' closing speed at contact, median.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from companion.docking.dock_mode import LAW_PID, LAW_SARSA
from sim.docking_trial import TrialResult, TrialSpec, chain

LAW_NAMES = {LAW_PID: "PID", LAW_SARSA: "SARSA"}
SCENARIOS = ("noisy", "river")


@dataclass(frozen=True)
class Cell:
    law: int
    dist_enable: bool
    scenario: str

    @property
    def name(self) -> str:
        return (f"{LAW_NAMES.get(self.law, self.law)} / rejection "
                f"{'on' if self.dist_enable else 'off'} / {self.scenario}")


def grid(laws: Sequence[int] = (LAW_PID, LAW_SARSA), rejection: Sequence[bool] = (False, True),
         scenarios: Sequence[str] = SCENARIOS) -> list[Cell]:
    return [Cell(law, d, s) for s in scenarios for law in laws for d in rejection]


def chains(cell: Cell, trials: int, chain_len: int, seed: int,
           params: tuple[tuple[str, float], ...] = ()) -> list[list[TrialSpec]]:
    specs = [TrialSpec(cell.law, cell.dist_enable, cell.scenario, seed + k, params)
             for k in range(trials)]
    return [specs[i:i + chain_len] for i in range(0, trials, chain_len)]


def run_grid(cells: Sequence[Cell], trials: int, chain_len: int, seed: int, executor: Executor,
             params: tuple[tuple[str, float], ...] = (),
             on_done: Callable[[int], None] | None = None) -> dict[Cell, list[TrialResult]]:
    """Every cell's trials, in trial order; `on_done(n)` as each job's n trials finish."""
    jobs: dict[Future, tuple[Cell, int]] = {}
    for cell in cells:
        for i, specs in enumerate(chains(cell, trials, chain_len, seed, params)):
            jobs[executor.submit(chain, specs)] = (cell, i)
    done: dict[tuple[Cell, int], list[TrialResult]] = {}
    for fut in as_completed(jobs):
        done[jobs[fut]] = fut.result()
        if on_done is not None:
            on_done(len(done[jobs[fut]]))
    return {cell: [r for i in range(math.ceil(trials / chain_len)) for r in done[(cell, i)]]
            for cell in cells}


def make_executor(jobs: int, dask_address: str | None) -> Executor:
    """A local process pool, or a Dask cluster's executor at `dask_address`."""
    if dask_address is None:
        return ProcessPoolExecutor(max_workers=jobs)
    try:
        from distributed import Client
    except ImportError:
        raise SystemExit("--dask needs dask.distributed: pip install 'corral[dask]'") from None
    return DaskExecutor(Client(dask_address))


class DaskExecutor(Executor):
    """The Client's own `concurrent.futures` executor, closing its client on shutdown."""

    def __init__(self, client: object) -> None:
        self.client = client
        self._executor = client.get_executor()  # type: ignore[attr-defined]

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def, override]
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait)
        self.client.close()  # type: ignore[attr-defined]


# ------------------------------------------------------------------ figures
@dataclass(frozen=True)
class CellFigures:
    cell: Cell
    trials: int
    successes: int
    median_s: float
    p90_s: float
    rms_error_px: float
    oscillation_px: float
    q_variance: float
    contact_speed_m_s: float

    @property
    def success_rate(self) -> float:
        return self.successes / self.trials if self.trials else math.nan

    def row(self) -> dict[str, object]:
        return {"law": LAW_NAMES.get(self.cell.law, str(self.cell.law)),
                "rejection": "on" if self.cell.dist_enable else "off",
                "scenario": self.cell.scenario, "trials": self.trials,
                "success_rate": self.success_rate, "median_s": self.median_s,
                "p90_s": self.p90_s, "rms_error_px": self.rms_error_px,
                "oscillation_px": self.oscillation_px, "q_variance": self.q_variance,
                "contact_speed_m_s": self.contact_speed_m_s}


def _mean(values: Iterable[float]) -> float:
    v = [x for x in values if not math.isnan(x)]
    return float(np.mean(v)) if v else math.nan


def figures(cell: Cell, results: Sequence[TrialResult]) -> CellFigures:
    times = [r.time_s for r in results if r.success and r.time_s is not None]
    return CellFigures(
        cell, len(results), len(times),
        float(np.median(times)) if times else math.nan,
        float(np.percentile(times, 90)) if times else math.nan,
        _mean(r.rms_error_px for r in results), _mean(r.oscillation_px for r in results),
        _mean(r.q_variance for r in results) if cell.law == LAW_SARSA else math.nan,
        float(np.median(speeds)) if (speeds := [r.contact_speed_m_s for r in results
                                                if r.contact_speed_m_s is not None]) else math.nan)


def _fmt(v: object, digits: int = 1) -> str:
    if isinstance(v, float):
        return "—" if math.isnan(v) else f"{v:.{digits}f}"
    return str(v)


def markdown(rows: Sequence[CellFigures]) -> str:
    lines = ["| law | rejection | scenario | trials | success | median s | p90 s | "
             "RMS error px | oscillation px | Q variance | contact m/s |", "|---" * 11 + "|"]
    for f in rows:
        r = f.row()
        lines.append(f"| {r['law']} | {r['rejection']} | {r['scenario']} | {f.trials} | "
                     f"{f.successes}/{f.trials} | {_fmt(f.median_s, 2)} | {_fmt(f.p90_s, 2)} | "
                     f"{_fmt(f.rms_error_px)} | {_fmt(f.oscillation_px)} | "
                     f"{_fmt(f.q_variance, 3)} | {_fmt(f.contact_speed_m_s, 2)} |")
    return "\n".join(lines) + "\n"


def _json_value(v: object) -> object:
    return None if isinstance(v, float) and math.isnan(v) else v


def write_tables(out: Path, rows: Sequence[CellFigures], meta: dict[str, object],
                 by_trial: dict[Cell, list[TrialResult]]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "docking.md").write_text(markdown(rows))
    trials = [{"law": LAW_NAMES[c.law], "rejection": c.dist_enable, "scenario": c.scenario,
               "seed": r.spec.seed, "success": r.success, "reason": r.reason,
               "time_s": r.time_s, "rms_error_px": _json_value(r.rms_error_px),
               "oscillation_px": r.oscillation_px, "q_variance": _json_value(r.q_variance),
               "contact_speed_m_s": r.contact_speed_m_s, "cpu_s": round(r.cpu_s, 3)}
              for c, rs in by_trial.items() for r in rs]
    (out / "docking.json").write_text(json.dumps(
        {"meta": meta, "cells": [{k: _json_value(v) for k, v in f.row().items()} for f in rows],
         "trials": trials}, indent=1, allow_nan=False) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0].row()) if rows else [])
    w.writeheader()
    for f in rows:
        w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v)
                    for k, v in f.row().items()})
    (out / "docking.csv").write_text(buf.getvalue())


def plot(out: Path, by_trial: dict[Cell, list[TrialResult]], chain_len: int) -> list[Path]:
    """Fig. 12 (Q of the executed policy against time, rejection off | on), Fig. 13 and 15
    (centroid error against time, PID | SARSA, noisy and river), and SARSA's docking time
    against PID's over the trials of a chain (the paper's 7 s → 5 s as its trials went on)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def cell(law: int, dist: bool, scenario: str) -> list[TrialResult]:
        return by_trial.get(Cell(law, dist, scenario), [])

    written = []
    scen = next((s for s in SCENARIOS if cell(LAW_SARSA, False, s)), None)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, dist in zip(axes, (False, True), strict=True):
        for r in (cell(LAW_SARSA, dist, scen) if scen else [])[:4]:
            t, q = zip(*r.q_trace, strict=True) if r.q_trace else ((), ())
            ax.plot(t, q, lw=1, label=f"seed {r.spec.seed}")
        ax.set_title(f"SARSA, rejection {'on' if dist else 'off'} ({scen})")
        ax.set_xlabel("time s")
        _legend(ax)
    axes[0].set_ylabel("Q(s, a) of the executed policy")
    written.append(_save(fig, out / "fig12_q_values.png"))

    for name, scenario in (("fig13_noisy", "noisy"), ("fig15_river", "river")):
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
        for ax, law in zip(axes, (LAW_PID, LAW_SARSA), strict=True):
            for dist, style, n in ((False, ":", 2), (True, "-", 3)):
                for r in cell(law, dist, scenario)[:n]:
                    if r.seen_px:
                        t, e = zip(*r.seen_px, strict=True)
                        ax.plot(t, e, style, lw=1,
                                label=f"rejection {'on' if dist else 'off'}, seed {r.spec.seed}")
            ax.axhline(0, color="k", lw=0.5)
            ax.set_title(f"{LAW_NAMES[law]} ({scenario})")
            ax.set_xlabel("time s")
            _legend(ax)
        axes[0].set_ylabel("centroid error px (as seen)")
        written.append(_save(fig, out / f"{name}.png"))

    # Over the trials of a chain, SARSA's time less PID's on the same seed (the same start,
    # drift and sea): what the start pose adds cancels, what the learner learned remains.
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for scenario in SCENARIOS:
        for dist in (False, True):
            rl, pid = cell(LAW_SARSA, dist, scenario), cell(LAW_PID, dist, scenario)
            if not rl or not pid:
                continue
            diffs = [[a.time_s - b.time_s for a, b in zip(rl[k::chain_len], pid[k::chain_len],
                                                          strict=True)
                      if a.time_s is not None and b.time_s is not None]
                     for k in range(chain_len)]
            ax.plot(range(1, chain_len + 1), [np.median(d) if d else np.nan for d in diffs],
                    "o-" if dist else "o:",
                    label=f"{scenario}, rejection {'on' if dist else 'off'}")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("trial within a chain (the learner carries its table along)")
    ax.set_ylabel("SARSA − PID docking time s\n(same seed, median over chains)")
    _legend(ax)
    written.append(_save(fig, out / "docking_time_over_trials.png"))
    return written


def _legend(ax: object) -> None:
    if ax.get_legend_handles_labels()[0]:  # type: ignore[attr-defined]
        ax.legend(fontsize=7)  # type: ignore[attr-defined]


def _save(fig: object, path: Path) -> Path:
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    import matplotlib.pyplot as plt

    plt.close(fig)  # type: ignore[arg-type]
    return path
