"""Browser end-to-end fixtures: the real server as a subprocess, Debian's Chromium via Playwright.

The server runs with ``--test-hooks``, which adds ``GET /state`` (JSON: every tab's session
snapshot, render state, pilot and loop stats) and ``GET /command`` on the pilot input port,
bound to 127.0.0.1. Tests assert on simulation state, never on pixels: software WebGL
renders at 3-20 fps here.

Chromium must be at ``/usr/bin/chromium`` (``apt-get install -y chromium``); when it is
missing the tests fail, they do not skip. ``playwright install`` is never used.
"""

from __future__ import annotations

import os

import pytest

from pgb import CHROMIUM, CHROMIUM_ARGS, ServerProc, open_tab


# module scope, not session: a live sync Playwright keeps an asyncio loop running in the
# main thread, which breaks every later test that calls asyncio.run() or starts Playwright
@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: install it with `apt-get install -y chromium` (as root)")
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    # launch() gives every run a fresh temporary user data dir of its own
    b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
    yield b
    b.close()
    pw.stop()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("pg")
    db = root / "tallies.sqlite3"
    # the user's models folder holds one corrupt checkpoint, which the UI must survive
    models = root / "data" / "arena-playground" / "models"
    models.mkdir(parents=True)
    (models / "broken_tank.safetensors").write_bytes(b"this is not a checkpoint")
    s = ServerProc(db, "--opponent", "random", "--round-seconds", "5", "--best-of", "9",
                   "--countdown", "0.3", "--result-seconds", "0.5", env={"XDG_DATA_HOME": str(root / "data")})
    yield s
    s.stop()


@pytest.fixture
def tab(browser, server):
    page, cid = open_tab(browser, server)
    yield page, cid
    page.close()
