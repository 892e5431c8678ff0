"""Fixtures of the browser tests: one backend + console pair for the session, Chromium pages.

Skipped when Chromium or Playwright is missing (``apt-get install -y chromium``).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tests.browser import harness as h

playwright_api = pytest.importorskip("playwright.sync_api")
if shutil.which(h.CHROMIUM) is None:
    pytest.skip(f"{h.CHROMIUM} not installed", allow_module_level=True)


@dataclass
class Stack:
    """A running backend and console, and the test's own Zenoh probe of the backend."""

    backend: h.Proc
    console: h.Proc
    zenoh_port: int
    http_port: int
    probe: h.StateProbe

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"


def start_stack(
    log_dir: Path, client_id: str = "console-test", backend_args: tuple[str, ...] = ()
) -> Stack:
    zenoh_port, http_port = h.free_port(), h.free_port()
    backend = h.backend_proc(zenoh_port, log_dir, extra=backend_args).start()
    console = h.console_proc(http_port, zenoh_port, log_dir, client_id).start()
    probe = h.StateProbe(zenoh_port)
    stack = Stack(backend, console, zenoh_port, http_port, probe)
    try:
        h.wait_for(
            lambda: probe.state is not None or _dead(backend),
            "the backend's first state",
            h.START_TIMEOUT_S,
        )
        h.wait_http(stack.url, console)
    except BaseException:
        stop_stack(stack)
        raise
    return stack


def _dead(proc: h.Proc) -> bool:
    if not proc.running:
        raise AssertionError(f"{proc.name} exited:\n{proc.log_tail()}")
    return False


def stop_stack(stack: Stack) -> None:
    stack.probe.close()
    stack.console.stop()
    stack.backend.stop()


@pytest.fixture(scope="session")
def log_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("browser-logs")


@pytest.fixture(scope="session")
def stack(log_dir: Path) -> Iterator[Stack]:
    s = start_stack(log_dir)
    yield s
    stop_stack(s)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """A Chromium per module: a page a failed test left open (still rendering, still a
    client of its console) ends with its module instead of slowing every later test."""
    with playwright_api.sync_playwright() as pw:
        b = h.launch_browser(pw)
        yield b
        b.close()


@pytest.fixture
def page(browser: Any, stack: Stack) -> Iterator[Any]:
    p = h.open_console(browser, stack.url)
    yield p
    p.close()
