"""The console survives its backend: "disconnected" while it is gone, live again when it returns.

Its own backend and console (the session's pair is left alone): the backend is stopped and
started again on the same port with kernels to compile (a numba cache that lacks one module's,
as after a change to it; an empty cache would spend a minute and a half compiling them all to
show the same thing), and the page says so, then recovers without a reload.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.browser import harness as h
from tests.browser.conftest import Stack, start_stack, stop_stack

#: The kernel module the restarted backend finds no cache for: the localization filter's, whose
#: compilation takes long enough (seconds) for the page to show it.
UNCACHED_MODULE = "ekf_kernel"


def cache_without(dest: Path, module: str) -> tuple[int, int]:
    """Fill ``dest`` (a ``NUMBA_CACHE_DIR``) with the tree's compiled kernels (numba's
    ``__pycache__`` files under ``sim/``, laid out as numba's user-provided cache locator
    names them) except ``module``'s; the counts of files copied and left out."""
    copied = dropped = 0
    for cache in (h.ROOT / "sim").glob("**/__pycache__"):
        source_dir = cache.parent.resolve()
        sub = dest / f"{source_dir.name}_{hashlib.sha1(str(source_dir).encode()).hexdigest()}"
        for f in cache.iterdir():
            if f.suffix not in (".nbi", ".nbc"):
                continue
            if f.name.startswith(module + "."):
                dropped += 1
                continue
            sub.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, sub / f.name)
            copied += 1
    return copied, dropped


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
        h.wait_status(page, "disconnected")
        assert page.get_by_role("button", name="+Z", exact=True).is_disabled()
        stale = line.text_content()

        # One module's kernels to compile (the rest load from the cache): seconds of start.
        cache_dir = tmp_path / "numba-cache"
        copied, dropped = cache_without(cache_dir, UNCACHED_MODULE)
        if not dropped:  # a tree whose kernels were never compiled: every one compiles now
            print(f"no cached {UNCACHED_MODULE} kernels: the backend compiles them all")
        fresh = {"NUMBA_CACHE_DIR": str(cache_dir)}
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


def _drop_websockets(http_port: int) -> bool:
    """Abort the browser's TCP connections to the console (``ss -K``, as a network fault
    would); whether any was aborted."""
    ss = shutil.which("ss")
    if ss is None:
        return False
    out = subprocess.run(
        [ss, "-K", "-t", "dst", "127.0.0.1", "dport", "=", str(http_port)],
        capture_output=True,
        text=True,
        check=False,
    )
    return out.returncode == 0 and "ESTAB" in out.stdout


def test_a_dropped_websocket_releases_control_and_the_page_says_why(
    browser: Any, own_stack: Stack
) -> None:
    """A websocket drop brings the page back as a new viser client: the old tab's lease is
    released (nobody holds it), and the new tab says why it lost control; its jog buttons are
    disabled and a click moves nothing. This is one way a click reaches no new target."""
    page = h.open_console(browser, own_stack.url)
    try:
        tab_id = h.take_control(page, own_stack.probe)
        if not _drop_websockets(own_stack.http_port):
            pytest.skip("cannot abort TCP connections here (ss -K)")
        own_stack.probe.wait_state(lambda s: s.lease is None, "the lease released", 10.0)
        notice = page.locator(".mantine-Notification-root", has_text="Control was released")
        notice.wait_for(timeout=h.ACTION_TIMEOUT_S * 1e3)
        assert tab_id in (notice.text_content() or "")
        plus_z = page.get_by_role("button", name="+Z", exact=True)
        h.wait_for(plus_z.is_disabled, "+Z disabled in the new tab", 10.0)
        target = own_stack.probe.state.target_position
        plus_z.dispatch_event("click")
        page.wait_for_timeout(1000)
        assert own_stack.probe.state.target_position == target
        assert own_stack.probe.state.lease is None
    finally:
        page.close()
