from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from mission.gcs_client import Gcs
from tests.sitl.sim_process import SimProcess, free_udp_port


@pytest.fixture
def port() -> int:
    return free_udp_port()


@pytest.fixture
def state_dir(tmp_path: Path) -> Path:
    return tmp_path / "state"


@pytest.fixture
def sim(state_dir: Path, port: int) -> Iterator[SimProcess]:
    with SimProcess(state_dir, port, tlog=state_dir.parent / "sim.tlog") as proc:
        yield proc


@pytest.fixture
def gcs(sim: SimProcess, port: int) -> Iterator[Gcs]:
    g = Gcs(port)
    assert g.heartbeat(40.0) is not None, sim.log()  # its start-up, on a loaded machine
    assert g.wait_ready(), sim.log()
    yield g
    g.close()
