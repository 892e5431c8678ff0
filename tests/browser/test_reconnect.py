"""The console survives its backend: "disconnected" while it is gone, live again when it returns.

Its own backend and console (the session's pair is left alone): the backend is stopped and
started again on the same port, as on a fresh machine (an empty numba cache, so that it compiles
its kernels), and the page says so, then recovers without a reload.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.browser import harness as h
from tests.browser.conftest import Stack, start_stack, stop_stack


@pytest.fixture
def own_stack(log_dir: Path) -> Iterator[Stack]:
    s = start_stack(log_dir, client_id="console-reconnect")
    yield s
    stop_stack(s)


def test_backend_restart_shows_disconnected_then_starting_then_recovers(
    browser: Any, own_stack: Stack, tmp_path: Path
) -> None:
    page = h.open_console(browser, own_stack.url)
    try:
        line = page.get_by_text("applied state #")
        own_stack.backend.stop()
        h.wait_status(page, "disconnected", timeout_s=20.0)
        assert page.get_by_role("button", name="+Z", exact=True).is_disabled()
        stale = line.text_content()

        # A first run: no compiled kernels in the cache, so the start takes tens of seconds.
        fresh = {"NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
        own_stack.backend = h.backend_proc(
            own_stack.zenoh_port, own_stack.backend.log_path.parent, env=fresh
        )
        own_stack.backend.start()
        # Zenoh retries the connection on its own (backing off up to a few seconds).
        h.wait_status(page, "backend starting: compiling (first run only)", timeout_s=60.0)
        assert page.get_by_role("button", name="+Z", exact=True).is_disabled()
        h.wait_status(page, "connected", timeout_s=180.0)
        h.wait_for(lambda: line.text_content() != stale, "fresh state in the page", 20.0)
    finally:
        page.close()
