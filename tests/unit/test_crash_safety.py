"""SIGKILL a process while it writes parameters and missions; no file is ever broken or lost.

A child process keeps changing one parameter and then the mission, step after
step, and prints each step it completed. It is killed with SIGKILL, half the time
by this test after a seeded random delay, half the time by itself at a seeded
random line of `params.atomic` (so every point between the fsyncs and renames is
hit, deterministically). After each kill, loading the folder must give exactly the
state of the last completed step or of the one after it, whole: never a mix,
never an older step, never a file set aside as bad. The next child carries on
from what it loaded, so recovery (backup, stale temp files) is exercised too.

`CORRAL_CRASH_KILLS` sets the number of kills (default 60).
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from mission.items import MissionItem, MissionType, item
from mission.store import MissionStore
from params import ParamDef, ParamStore, ParamType

ROOT = Path(__file__).parents[2]
SLOTS = 4
DEFS = [ParamDef(f"SLOT_{i}", ParamType.INT32, 0, 0, 10**9, "", "A step number.")
        for i in range(SLOTS)]

CHILD = r"""
import os, signal, sys
from pathlib import Path
from tests.unit.test_crash_safety import DEFS, plan_for, step_of
from params import ParamStore
from mission.store import MissionStore
from mission.items import MissionType

folder, kill_at = Path(sys.argv[1]), int(sys.argv[2])
params = ParamStore(DEFS, folder / "params.parm")
missions = MissionStore(folder / "missions.json")
lines = 0

def tracer(frame, event, arg):
    if not frame.f_code.co_filename.endswith("atomic.py"):
        return None
    def local(frame, event, arg):
        global lines
        if event == "line":
            lines += 1
            if lines == kill_at:
                os.kill(os.getpid(), signal.SIGKILL)
        return local
    return local

if kill_at:
    sys.settrace(tracer)
k = step_of(params)
print("ready", k, flush=True)
while True:
    k += 1
    params.set(f"SLOT_{k % len(DEFS)}", k)
    missions.replace(MissionType.MISSION, plan_for(k))
    print("done", k, flush=True)
"""


def plan_for(k: int) -> list[MissionItem]:
    """The mission of step `k`: its length and every item depend on `k`."""
    return [item(i, 6, 16, 0.0, 0.0, 0.0, 0.0, 306190000 + 1000 * i + k % 997,
                 -963390000 - i, float(k)) for i in range(1 + k % 7)]


def step_of(params: ParamStore) -> int:
    return int(max(params.get(d.name) for d in DEFS))


def params_after(k: int) -> dict[str, int]:
    """Hand calculation: slot i holds the last step j <= k with j % SLOTS == i, else 0."""
    out = {}
    for i in range(SLOTS):
        j = k - ((k - i) % SLOTS)
        out[f"SLOT_{i}"] = j if j > 0 else 0
    return out


def run_child(folder: Path, kill_at: int, delay_s: float) -> tuple[int, int]:
    """One child killed by SIGKILL: (step it started from, last step it completed)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(folder), str(kill_at)],
                            stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    assert proc.stdout is not None
    ready = proc.stdout.readline().split()
    assert ready[:1] == ["ready"], f"child did not start: {ready}"
    if not kill_at:
        threading.Event().wait(delay_s)
        proc.send_signal(signal.SIGKILL)
    out = proc.stdout.read().split()
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the child must die by SIGKILL, not finish"
    done = [int(w) for w in out[1::2] if w.isdigit()]
    return int(ready[1]), (done[-1] if done else int(ready[1]))


def test_sigkill_during_writes_never_breaks_or_loses_a_file(tmp_path: Path) -> None:
    kills = int(os.environ.get("CORRAL_CRASH_KILLS", "60"))
    rng = np.random.default_rng(7)
    folder = tmp_path / "boat"
    k_mission_before = 0
    seen = {"backup loaded": 0, "temp removed": 0, "self-kill": 0, "timer kill": 0}
    for n in range(kills):
        self_kill = n % 2 == 0
        kill_at = int(rng.integers(1, 120)) if self_kill else 0
        seen["self-kill" if self_kill else "timer kill"] += 1
        started, done = run_child(folder, kill_at, float(rng.uniform(0.0, 0.08)))
        params = ParamStore(DEFS, folder / "params.parm")
        missions = MissionStore(folder / "missions.json")
        k_params = step_of(params)
        mission = missions.get(MissionType.MISSION)
        k_mission = int(mission[0].z) if mission else 0
        where = f"kill {n} (kill_at={kill_at}, started at {started}, done {done})"
        assert k_params in (done, done + 1), where
        assert {d.name: params.get(d.name) for d in DEFS} == params_after(k_params), where
        # The mission is that of the last step completed, or of the one being written;
        # if none completed in this run, possibly still the one the run started with.
        allowed = {done, done + 1} | ({k_mission_before} if done == started else set())
        assert k_mission in allowed and k_mission <= k_params, where
        k_mission_before = k_mission
        if k_mission:
            assert [i.comparable() for i in mission] == \
                [i.comparable() for i in plan_for(k_mission)], where
        notices = params.notices + missions.notices
        assert not [x.text for x in notices if x.level >= logging.ERROR], where
        assert not list(folder.glob("*.bad-*")), where
        seen["backup loaded"] += sum("loaded the backup" in x.text for x in notices)
        seen["temp removed"] += sum("temporary" in x.text for x in notices)
    print(f"\n{kills} SIGKILLs: {seen}")
    assert step_of(ParamStore(DEFS, folder / "params.parm")) > 0  # the writes did progress
