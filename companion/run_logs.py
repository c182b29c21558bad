"""Where `corral run` writes: a rotating text log, and one tlog and CAN bus log per run.

Each start gets `corral-<n>.tlog` (and `corral-<n>.can.log` beside it) with n one more
than the highest there; only the newest `keep_runs` runs are kept, so an SD card that runs
for months does not fill. The text log rolls over at `max_bytes`.
"""

from __future__ import annotations

import logging
import logging.handlers
import re
from dataclasses import dataclass
from pathlib import Path

DEFAULT_KEEP_RUNS = 20
DEFAULT_MAX_BYTES = 10_000_000
_RUN = re.compile(r"corral-(\d+)\.tlog$")


@dataclass(frozen=True)
class RunLogs:
    dir: Path
    tlog: Path
    bus_log: Path
    text_log: Path


def start_run(log_dir: Path, keep_runs: int = DEFAULT_KEEP_RUNS,
              max_bytes: int = DEFAULT_MAX_BYTES) -> RunLogs:
    """Make the directory, prune old runs, attach the rotating text log; the paths."""
    log_dir.mkdir(parents=True, exist_ok=True)
    runs = sorted(int(m.group(1)) for p in log_dir.iterdir() if (m := _RUN.match(p.name)))
    for n in runs[: max(0, len(runs) - (keep_runs - 1))]:
        for old in log_dir.glob(f"corral-{n}.*"):
            old.unlink(missing_ok=True)
    n = (runs[-1] + 1) if runs else 1
    text_log = log_dir / "corral.log"
    handler = logging.handlers.RotatingFileHandler(text_log, maxBytes=max_bytes, backupCount=5)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.getLogger().addHandler(handler)
    logging.getLogger().setLevel(logging.INFO)
    return RunLogs(log_dir, log_dir / f"corral-{n}.tlog", log_dir / f"corral-{n}.can.log",
                   text_log)
