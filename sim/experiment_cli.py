"""`corral experiment`: the paper's experiments, reproducible from a seed.

    corral experiment docking [--trials N] [--chain K] [--seed S] [--out DIR]
                              [--jobs J | --dask ADDRESS] [--ci] [--set NAME=VALUE ...]

`docking` runs the grid {PID, SARSA} × {rejection off, on} × {noisy, river}
(`sim.docking_experiment`) and writes docking.md, docking.json, docking.csv and the
figures (PNG) to DIR. `--ci` is the grid's CI-sized form (4 trials a cell).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from companion.arguments import int_in
from companion.clock import perf_s
from params.catalog import all_params
from sim import docking_experiment as dx

CI_TRIALS = 4


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    known = {d.name for d in all_params()}
    if not sep or name not in known:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE with a known parameter")
    try:
        v = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r}: not a finite number")
    return name, v


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="corral experiment", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="experiment", required=True)
    d = sub.add_parser("docking", help="PID and SARSA, rejection off and on, noisy and river")
    d.add_argument("--trials", type=int_in(1, 10_000), default=20, help="trials per cell")
    d.add_argument("--chain", type=int_in(1, 1000), default=5,
                   help="trials per chain: a learner carries its table along a chain")
    d.add_argument("--seed", type=int_in(0, 2**31), default=1, help="seed of trial 0")
    d.add_argument("--out", type=Path, default=Path("docking-experiment"),
                   help="directory for the tables and figures")
    d.add_argument("--jobs", type=int_in(1, 256), default=os.cpu_count() or 1,
                   help="local worker processes")
    d.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run the jobs on this dask.distributed scheduler instead")
    d.add_argument("--ci", action="store_true", help=f"CI-sized: {CI_TRIALS} trials a cell")
    d.add_argument("--scenario", choices=dx.SCENARIOS, action="append",
                   help="only these seas (repeatable)")
    d.add_argument("--set", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter for the docking boat in every cell (repeatable)")
    d.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)
    trials = CI_TRIALS if args.ci else args.trials
    chain_len = min(args.chain, trials)
    cells = dx.grid(scenarios=tuple(args.scenario) if args.scenario else dx.SCENARIOS)
    params = tuple(args.set)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    start = perf_s()
    executor = dx.make_executor(args.jobs, args.dask)
    try:
        with Progress("[progress.description]{task.description}", BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn()) as bar:
            task = bar.add_task("docking trials", total=len(cells) * trials)
            by_cell = dx.run_grid(cells, trials, chain_len, args.seed, executor, params,
                                  on_done=lambda n: bar.advance(task, n))
    finally:
        executor.shutdown()
    wall_s = perf_s() - start
    rows = [dx.figures(c, by_cell[c]) for c in cells]
    cpu_s = sum(r.cpu_s for rs in by_cell.values() for r in rs)
    meta = {"trials_per_cell": trials, "chain": chain_len, "seed": args.seed,
            "params": dict(params), "wall_s": round(wall_s, 1), "cpu_s": round(cpu_s, 1),
            "executor": f"dask {args.dask}" if args.dask else f"{args.jobs} processes"}
    dx.write_tables(args.out, rows, meta, by_cell)
    if not args.no_plots:
        dx.plot(args.out, by_cell, chain_len)
    print(dx.markdown(rows))
    print(f"{len(cells) * trials} trials in {wall_s:.0f} s ({meta['executor']}), "
          f"{cpu_s:.0f} CPU-s ({cpu_s / (len(cells) * trials):.2f} a trial); "
          f"tables and figures in {args.out}/")
    return 0
