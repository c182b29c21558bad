"""The web tests' rigs: `corral sim` with 4 boats (one for the whole module, loopback
only), and headless Debian Chromium.

The browser is never skipped: without /usr/bin/chromium or Playwright's Python package
the tests fail and say which Debian packages to install (`make browser` does it)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.sitl.sim_process import SimProcess, free_udp_port
from tests.web.harness import ARTEFACTS, launch_browser


@pytest.fixture(scope="session")
def artefacts() -> Path:
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    return ARTEFACTS


@pytest.fixture(scope="module")
def sim4(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimProcess, int, Path]]:
    tmp = tmp_path_factory.mktemp("web-sim")
    port = free_udp_port()
    sim = SimProcess(tmp / "state", port, boats=4, speedup=1.0).start()
    yield sim, port, tmp
    sim.stop()


@pytest.fixture(scope="session")
def browser():  # type: ignore[no-untyped-def]
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("Playwright's Python package is missing: pip install playwright "
                    "(the browser is Debian's; never `playwright install`)")
    with sync_playwright() as p:
        try:
            b = launch_browser(p)
        except RuntimeError as e:
            pytest.fail(str(e))
        yield b
        b.close()

