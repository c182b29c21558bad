"""`corral run`'s log directory: a new numbered run each start, old runs pruned."""

from __future__ import annotations

import logging
from pathlib import Path

from companion.run_logs import start_run


def test_each_start_is_a_new_run_and_only_the_newest_are_kept(tmp_path: Path) -> None:
    for n in range(1, 26):
        (tmp_path / f"corral-{n}.tlog").write_bytes(b"x")
        (tmp_path / f"corral-{n}.can.log").write_text("(0.0) can0 123#00\n")
    root = logging.getLogger()
    before = list(root.handlers)
    try:
        logs = start_run(tmp_path, keep_runs=20)
    finally:
        for h in root.handlers[len(before):]:
            root.removeHandler(h)
            h.close()
    assert logs.tlog == tmp_path / "corral-26.tlog"
    assert logs.bus_log == tmp_path / "corral-26.can.log"
    kept = sorted(int(p.name.split("-")[1].split(".")[0]) for p in tmp_path.glob("*.tlog"))
    assert kept == list(range(7, 26))  # 19 old runs and the new one make 20
    assert not (tmp_path / "corral-6.can.log").exists()
