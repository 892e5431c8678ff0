"""Driving from the page in a real browser (real Playwright mouse and keyboard events), in the
stomach scene: a held pad button or key drives the target continuously and stops within 0.3 s
of the release; the camera layout shows the image, the crosshair and the controls unscrolled
at 1400 × 900 and 1280 × 720, and the 3D view is one click away."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.drive_view import CROSSHAIR_ID, VIEW_ID
from app.hotkeys import KEY_MAP
from tests.browser import harness as h
from tests.browser.conftest import Stack, start_stack, stop_stack

pytestmark = [pytest.mark.timeout(420), pytest.mark.realtime]
STOP_WITHIN_S = 0.3
HOLD_S = 1.5
PAD = ("Forward", "Back", "Left", "Right", "Up", "Down", "Pitch up", "Pitch down")


@pytest.fixture(scope="module")
def drive_stack(log_dir: Path) -> Iterator[Stack]:
    s = start_stack(log_dir, "console-drive", ("--scene", "stomach"))
    yield s
    stop_stack(s)


@pytest.fixture(scope="module")
def drive_page(browser: Any, drive_stack: Stack) -> Iterator[Any]:
    """One page for the module's tests (a page's first load in the stomach scene costs tens of
    seconds of software rendering); each test sets the layout and the lease it needs."""
    p = h.open_console(browser, drive_stack.url)
    yield p
    p.close()


def camera_layout(page: Any) -> None:
    """Switch the page to the camera layout (if it is not in it already)."""
    if not h.button(page, "Show 3D view").is_visible():
        # A DOM click: what the layout costs is not timed here (real clicks are, in the bench).
        h.button(page, "Drive by camera").dispatch_event("click")
    h.button(page, "Show 3D view").wait_for()


def assert_drives_and_stops(stack: Stack, press, release) -> None:
    """``press()`` then, :data:`HOLD_S` later, ``release()``: the target moved in many states
    while held (not one step), and its last change arrived within 0.3 s of the release."""
    probe = stack.probe
    before = np.asarray(probe.state.target_position), np.asarray(probe.state.target_heading)
    t0 = time.monotonic()
    press()
    time.sleep(HOLD_S)
    t_release = time.monotonic()
    release()
    time.sleep(1.5)  # long enough for a late stop to show
    moves = probe.target_moves(t0)
    held = [m for m in moves if m[0] <= t_release]
    assert len(held) >= 10, f"only {len(held)} target changes while held: not continuous"
    moved = np.linalg.norm(np.asarray(held[-1][1]) - before[0]) + np.linalg.norm(
        np.asarray(held[-1][2]) - before[1]
    )
    assert moved > 1e-3, f"the hold moved the target by only {moved:.2e}"
    last = moves[-1][0] - t_release
    assert last <= STOP_WITHIN_S, f"the target still moved {last:.3f} s after the release"


def test_holding_a_pad_button_drives_and_the_release_stops(drive_page: Any, drive_stack) -> None:
    h.take_control(drive_page, drive_stack.probe)
    camera_layout(drive_page)
    h.choose(drive_page, "Speed (%)", "25")  # a few mm: the stomach's wall stays far
    x, y = h.center(h.button(drive_page, "Back"))
    drive_page.mouse.move(x, y)
    assert_drives_and_stops(drive_stack, drive_page.mouse.down, drive_page.mouse.up)


def test_holding_a_key_drives_and_the_release_stops(drive_page: Any, drive_stack) -> None:
    h.take_control(drive_page, drive_stack.probe)
    camera_layout(drive_page)
    h.choose(drive_page, "Speed (%)", "25")
    key = next(code for code, label in KEY_MAP.items() if label == "Yaw left")
    drive_page.mouse.click(5, 5)  # focus the page, not a field (keys typed there are text)
    assert_drives_and_stops(
        drive_stack,
        lambda: drive_page.keyboard.down(key),
        lambda: drive_page.keyboard.up(key),
    )
    # ... and back the other way, so that the scene's next test starts near home.
    key = next(code for code, label in KEY_MAP.items() if label == "Yaw right")
    drive_page.keyboard.down(key)
    time.sleep(HOLD_S)
    drive_page.keyboard.up(key)


@pytest.mark.parametrize("size", [(1400, 900), (1280, 720)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_the_camera_layout_shows_image_crosshair_and_controls(
    drive_page: Any, drive_stack: Stack, size: tuple[int, int]
) -> None:
    page = drive_page
    page.set_viewport_size({"width": size[0], "height": size[1]})
    h.take_control(page, drive_stack.probe)
    camera_layout(page)
    # The view's HTML is replaced at each camera frame: measured by selector, in one script.
    image = f"#{VIEW_ID} img"
    assert h.rect_of(page, image, timeout_s=30.0) is not None, "no camera image"
    assert h.rect_of(page, f"#{CROSSHAIR_ID}", timeout_s=30.0) is not None, "no crosshair"
    # The page lays itself out again after the resize on its own time (a software-rendered
    # page under load: seconds): measured once the view fills the new viewport and fits in it
    # (the old layout may be too small or too large), for up to 30 s.
    deadline = time.monotonic() + 30.0
    while True:
        view = h.rect_of(page, f"#{VIEW_ID}")
        large = view is not None and view["width"] > 0.5 * size[0]
        laid_out = large and view["height"] > 0.9 * size[1]
        if (laid_out and h.inside_viewport(page, f"#{VIEW_ID}")) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert view is not None, "no large camera view"
    assert view["width"] > 0.5 * size[0] and view["height"] > 0.9 * size[1], view
    for what, locator in [
        ("camera image", image),
        ("crosshair", f"#{CROSSHAIR_ID}"),
        ("gate readout", "#magcap-drive-gate"),
        *[(label, h.button(page, label)) for label in PAD],
        ("yaw", h.button(page, "Yaw right")),
        ("E-STOP", h.button(page, "E-STOP")),
        ("Release", h.button(page, "Release")),
        ("3D view", h.button(page, "Show 3D view")),
    ]:
        assert h.inside_viewport(page, locator), f"{what} is not on screen unscrolled"
    # The 3D canvas is hidden, not drawn under the view.
    assert not page.locator("canvas[data-engine]").is_visible()


def test_the_3d_view_is_one_click_away(browser: Any, drive_stack: Stack, drive_page: Any) -> None:
    # A page of its own, in the camera layout for seconds only: the scene's updates that a
    # hidden canvas leaves queued are applied when it shows again, which takes minutes after
    # minutes hidden (a known limit, docs/operator.md). The module's page is closed first (it
    # is the last test): two software-rendered pages of the stomach share two cores.
    drive_page.close()
    page = h.open_console(browser, drive_stack.url)
    try:
        _back_to_3d(page)
    finally:
        page.close()


def _back_to_3d(page: Any) -> None:
    camera_layout(page)
    assert not page.locator("canvas[data-engine]").is_visible()
    h.button(page, "Show 3D view").dispatch_event("click")
    # The 3D view draws again: in software rendering the stomach scene's first frames after
    # the canvas reappears take tens of seconds (measured 27 s on a loaded 2-core machine),
    # and the panel's update waits for them.
    h.button(page, "Drive by camera").wait_for(timeout=150_000)
    page.locator("canvas[data-engine]").wait_for(state="visible", timeout=30_000)
    assert not page.locator(f"#{VIEW_ID}").count() or not page.locator(f"#{VIEW_ID}").is_visible()
