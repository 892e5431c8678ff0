"""Helpers of the browser tests: real processes on free ports, a Zenoh state probe, page helpers.

The tests drive Debian's Chromium through Playwright's Python client (Playwright cannot
download its own browser here) against the real ``python -m server`` and ``python -m app``.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from server import protocol as proto
from server.zenoh_config import client_config

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
START_TIMEOUT_S = 60.0
"""Generous: two cores shared by the backend, the console and a software-rendering browser."""
CONNECT_TIMEOUT_S = 120.0
"""Until a new page reads "connected": a hang detector. The backend's start is 4–5 s on a quiet
machine and 35 s or more under the parallel test phase, where a console and Chromium share it."""
ACTION_TIMEOUT_S = 60.0
"""A page action's or element's wait: a hang detector, not a claim (latencies are the bench's).
Under the parallel test phase a click on a page rendering in software waited more than 20 s."""
VIEWPORT = {"width": 1000, "height": 650}


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_for(
    predicate: Callable[[], Any],
    what: str,
    timeout_s: float = ACTION_TIMEOUT_S,
    poll_s: float = 0.05,
) -> Any:
    """Poll ``predicate`` until it returns something truthy; fail naming ``what``."""
    end = time.monotonic() + timeout_s
    while True:
        result = predicate()
        if result:
            return result
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)


class Proc:
    """A child process with its output in a log file; stopped with SIGTERM, then SIGKILL."""

    def __init__(
        self, name: str, args: list[str], log_dir: Path, env: dict[str, str] | None = None
    ) -> None:
        self.name = name
        self.args = args
        self.log_path = log_dir / f"{name}.log"
        self.env = env or {}
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> Proc:
        env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1", **self.env)
        self._log = open(self.log_path, "ab")  # noqa: SIM115 (closed in stop)
        self.proc = subprocess.Popen(
            [sys.executable, *self.args],
            cwd=ROOT,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )
        return self

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = 10.0) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=timeout_s)
        self.proc = None
        self._log.close()

    def log_tail(self, n: int = 40) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except FileNotFoundError:
            return ""


def backend_proc(
    port: int, log_dir: Path, env: dict[str, str] | None = None, extra: tuple[str, ...] = ()
) -> Proc:
    """``python -m server`` in real time on ``port`` (``env``: extra environment variables,
    ``extra``: extra arguments)."""
    args = ["-m", "server", "--port", str(port), "--speed", "1", *extra]
    return Proc(f"server-{port}", args, log_dir, env)


def console_proc(
    http_port: int, zenoh_port: int, log_dir: Path, client_id: str = "console-test"
) -> Proc:
    """``python -m app`` serving ``http_port``, a client of the backend on ``zenoh_port``."""
    args = [
        "-m",
        "app",
        "--port",
        str(http_port),
        "--zenoh-port",
        str(zenoh_port),
        "--client-id",
        client_id,
    ]
    return Proc(f"app-{http_port}", args, log_dir)


def wait_http(url: str, proc: Proc, timeout_s: float = START_TIMEOUT_S) -> None:
    """Wait until ``url`` answers (and fail early, with its log, if ``proc`` died)."""

    def up() -> bool:
        if not proc.running:
            raise AssertionError(f"{proc.name} exited:\n{proc.log_tail()}")
        try:
            with urllib.request.urlopen(url, timeout=1.0):
                return True
        except OSError:
            return False

    wait_for(up, f"{url} to answer", timeout_s, poll_s=0.2)


class StateProbe:
    """The test's own Zenoh client of the backend: latest state and a few direct commands."""

    def __init__(self, zenoh_port: int) -> None:
        self.session = zenoh.open(client_config(zenoh_port))
        self.state: proto.State | None = None
        self.count = 0
        """States of new content received (:func:`server.protocol.is_new_content`)."""
        self._lock = threading.Lock()
        self._history: list[proto.State] = []
        self._moves: list[tuple[float, proto.Vec3, proto.Vec3]] = []
        self._sub = self.session.declare_subscriber(proto.KEY_STATE, self._on_state)
        self.token: str | None = None
        """The lease token of :meth:`take_lease` (None before)."""

    def take_lease(self, client_id: str) -> proto.Reply:
        """Take the lease as ``client_id``; its token is kept in :attr:`token`."""
        reply = self.command(proto.LeaseCommand(client=client_id, action="take"))
        self.token = reply.token
        return reply

    def _on_state(self, sample: zenoh.Sample) -> None:
        state = proto.decode_state(sample.payload)
        with self._lock:
            self.count += proto.is_new_content(self.state, state)
            self.state = state
            self._history.append(state)
            del self._history[:-2000]
            last = self._moves[-1][1:] if self._moves else None
            target = (state.target_position, state.target_heading)
            if target != last:
                self._moves.append((time.monotonic(), *target))
                del self._moves[:-2000]

    def target_moves(self, since: float) -> list[tuple[float, proto.Vec3, proto.Vec3]]:
        """Each change of the target (position, heading) that arrived at ``time.monotonic()``
        ≥ ``since``, with its arrival time: what a subscriber saw, when it saw it."""
        with self._lock:
            return [m for m in self._moves if m[0] >= since]

    def since(self, t: float) -> list[proto.State]:
        """States with simulation time ≥ ``t``."""
        with self._lock:
            return [s for s in self._history if s.t >= t]

    def wait_state(
        self,
        predicate: Callable[[proto.State], bool],
        what: str,
        timeout_s: float = ACTION_TIMEOUT_S,
    ) -> proto.State:
        """The first state (latest seen) satisfying ``predicate``."""

        def check() -> proto.State | None:
            s = self.state
            return s if s is not None and predicate(s) else None

        return wait_for(check, what, timeout_s)

    def command(self, command: Any, timeout_s: float = 5.0) -> proto.Reply:
        """Send one command directly (test set-up, not what is under test)."""
        name = proto.COMMAND_NAMES[type(command)]
        for reply in self.session.get(
            proto.cmd_key(name), payload=proto.encode(command), timeout=timeout_s
        ):
            if reply.ok is not None:
                return proto.decode_reply(reply.ok.payload)
        raise AssertionError(f"no reply to {name}")

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


# ------------------------------------------------------------------------------------------
# Page helpers
# ------------------------------------------------------------------------------------------


def launch_browser(playwright: Any) -> Any:
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def open_console(browser: Any, url: str) -> Any:
    """A new page on the console, once it shows "connected" and the first applied state."""
    page = browser.new_page(viewport=VIEWPORT)
    try:
        page.set_default_timeout(ACTION_TIMEOUT_S * 1e3)
        page.goto(url, timeout=CONNECT_TIMEOUT_S * 1e3)
        wait_status(page, "connected", timeout_s=CONNECT_TIMEOUT_S)
        page.get_by_text("applied state #").wait_for(timeout=CONNECT_TIMEOUT_S * 1e3)
        close_software_notice(page)
    except BaseException:
        # A page left open keeps rendering (software WebGL) and starves every later one.
        page.close()
        raise
    return page


def wait_status(page: Any, text: str, timeout_s: float = ACTION_TIMEOUT_S) -> None:
    """Wait until the connection status reads exactly ``text``."""
    page.wait_for_function(
        "t => { const e = document.getElementById('magcap-status');"
        " return e && e.textContent === t; }",
        arg=text,
        timeout=timeout_s * 1e3,
    )


def close_software_notice(page: Any) -> None:
    """Close viser's "software rendering" notice (SwiftShader), if shown, so it hides nothing."""
    notice = page.locator(".mantine-Notification-root", has_text="Software WebGL rendering")
    try:
        notice.first.wait_for(timeout=3_000)
    except Exception:
        return
    for i in range(notice.count()):
        close = notice.nth(i).locator("button")
        if close.count():
            close.first.click(timeout=CONNECT_TIMEOUT_S * 1e3)


def button(page: Any, label: str) -> Any:
    """The panel button labelled exactly ``label``."""
    return page.get_by_role("button", name=label, exact=True)


def open_tab(page: Any, name: str) -> None:
    page.get_by_role("tab", name=name, exact=True).click()


def choose(page: Any, label: str, option: str) -> None:
    """Pick ``option`` in the panel dropdown labelled ``label`` (and make sure it closed)."""
    page.get_by_label(label, exact=True).click()
    page.get_by_role("option", name=option, exact=True).click()
    listbox = page.get_by_role("listbox")
    try:
        listbox.wait_for(state="hidden", timeout=3_000)
    except Exception:
        page.keyboard.press("Escape")  # an open dropdown would cover the buttons below it
        listbox.wait_for(state="hidden", timeout=ACTION_TIMEOUT_S * 1e3)


def center(locator: Any) -> tuple[float, float]:
    """The centre of an element on the page (for real mouse events)."""
    box = locator.bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def box_of(locator: Any, attempts: int = 10) -> dict[str, float] | None:
    """The element's bounding box; a few tries, because an element whose HTML is replaced at
    each camera frame can be detached between Playwright's lookup and its measure."""
    for _ in range(attempts):
        if (box := locator.bounding_box()) is not None:
            return box
        time.sleep(0.05)
    return None


_RECT_JS = """css => { const e = document.querySelector(css); if (!e) return null;
  const r = e.getBoundingClientRect(); if (r.width <= 0 || r.height <= 0) return null;
  return {x: r.x, y: r.y, width: r.width, height: r.height}; }"""


def rect_of(page: Any, css: str, timeout_s: float = 10.0) -> dict[str, float] | None:
    """The bounding box of the first element matching ``css``, measured in one script run:
    lookup and measure in the same task, so an element whose HTML each camera frame replaces
    cannot be detached in between (as it can between a locator's lookup and its measure).
    None when no drawn element matches within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        box = page.evaluate(_RECT_JS, css)
        if box is not None or time.monotonic() > deadline:
            return box
        time.sleep(0.05)


def inside_viewport(page: Any, locator: Any) -> bool:
    """Whether the element is drawn and wholly inside the viewport (reachable unscrolled).
    ``locator``: a Playwright locator, or a CSS selector (see :func:`rect_of`)."""
    box = rect_of(page, locator) if isinstance(locator, str) else box_of(locator)
    size = page.viewport_size
    return (
        box is not None
        and box["width"] > 0
        and box["height"] > 0
        and box["x"] >= 0
        and box["y"] >= 0
        and box["x"] + box["width"] <= size["width"] + 0.5
        and box["y"] + box["height"] <= size["height"] + 0.5
    )


def text_input(page: Any, label: str) -> Any:
    """viser's text input labelled ``label`` (its label has no ``for`` to an id: found by the
    row holding both)."""
    return page.locator(
        f"xpath=//label[normalize-space()='{label}']/ancestor::div[.//input][1]//input"
    )


def take_control(page: Any, probe: StateProbe) -> str:
    """Click "Take control"; once the backend names this tab the holder, its id."""
    if not button(page, "Release").is_visible():
        button(page, "Take control").click()
    button(page, "Release").wait_for()
    tab_id = page.locator("#magcap-lease-id").text_content() or ""
    probe.wait_state(lambda s: s.lease == tab_id, f"the lease of {tab_id}")
    return tab_id
