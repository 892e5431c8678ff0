"""The console in a real browser, against the real backend and console processes.

Each test opens its own tab (a fresh client id, hence a fresh lease identity); the backend and
the console run for the whole session (see ``conftest.py``). Checks read the page's DOM and,
independently, the backend's ``magcap/state`` through the test's own Zenoh subscriber.
"""

from __future__ import annotations

import io
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from server import protocol as proto
from tests.browser import harness as h
from tests.browser.conftest import Stack

MM = 1e-3
HOME_TOLERANCE_M = 1e-6


def go_home(page: Any, stack: Stack) -> None:
    """Take control, clear any e-stop or preset and return to the hover above the tank centre."""
    h.take_control(page, stack.probe)
    h.button(page, "Reset").click()
    stack.probe.wait_state(
        lambda s: (
            not s.estop
            and s.preset_state is not proto.PresetState.RUNNING
            and s.target_heading[2] < -0.9999
            and s.tracking_error_m < 0.004
        ),
        "the home hover (reset, settled)",
        timeout_s=30.0,
    )


def canvas_stats(page: Any) -> tuple[float, int]:
    """Pixel standard deviation and number of distinct colours of the 3D canvas."""
    png = page.locator("canvas").first.screenshot()
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    colours = np.unique(pixels.reshape(-1, 3) // 4, axis=0)  # 6 bits per channel
    return float(pixels.std()), len(colours)


def test_page_loads_and_canvas_is_not_blank(page: Any, stack: Stack) -> None:
    # The arm's meshes arrive after the page: give the renderer time to draw them.
    page.wait_for_timeout(3000)
    std, colours = canvas_stats(page)
    assert std > 15.0, f"canvas looks blank (pixel std {std:.1f})"
    assert colours > 150, f"canvas looks blank ({colours} distinct colours)"
    assert page.get_by_text("observer").first.is_visible()


def test_plus_z_moves_the_target_by_one_step(page: Any, stack: Stack) -> None:
    h.take_control(page, stack.probe)
    if stack.probe.state.estop:
        go_home(page, stack)
    before = np.asarray(stack.probe.state.target_position)
    h.button(page, "+Z").click()
    after = stack.probe.wait_state(
        lambda s: abs(s.target_position[2] - before[2] - 1.0 * MM) < HOME_TOLERANCE_M,
        "the target 1 mm higher",
    )
    np.testing.assert_allclose(after.target_position[:2], before[:2], atol=HOME_TOLERANCE_M)
    # The page shows the new target too (its applied-state line, in mm).
    page.get_by_text(f"{1e3 * after.target_position[2]:7.1f}".strip()).first.wait_for()


@pytest.mark.realtime  # a hold's start and stop are wall-clock behaviour
def test_holding_a_jog_button_drives_continuously(page: Any, stack: Stack) -> None:
    h.take_control(page, stack.probe)
    if stack.probe.state.estop:
        go_home(page, stack)
    before = stack.probe.state.target_position[0]
    h.button(page, "-X").scroll_into_view_if_needed()  # below the camera view on a small page
    box = h.button(page, "-X").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.wait_for_timeout(1500)
    page.mouse.up()
    # Held for about 1.3 s (the hold starts at the third tick), it drives a twist at the
    # backend's speed limit (tests/browser/test_drive.py times the stop): well over a step.
    moved = (
        before
        - stack.probe.wait_state(
            lambda s: before - s.target_position[0] > 1.5 * MM, "the held jog to move the target"
        ).target_position[0]
    )
    assert moved > 1.5 * MM

    # ... and it stops once released: the console sends a zero twist at the release (or
    # HOLD_GRACE_S after the browser's last tick), the backend's dead-man backs it up.
    def still() -> bool:
        x1 = stack.probe.state.target_position[0]
        time.sleep(0.5)
        return abs(stack.probe.state.target_position[0] - x1) < 1e-9

    h.wait_for(still, "the held jog to stop", timeout_s=5.0, poll_s=0.0)


def set_threshold(page: Any, stack: Stack, value: float) -> None:
    """Type a threshold (one decimal, as the input's step) into the Gate tab; wait for it."""
    h.open_tab(page, "Gate")
    box = page.get_by_label("Threshold w", exact=True)
    box.wait_for()
    for attempt in range(3):  # a tab still opening may swallow the first typing
        box.fill(f"{value:.1f}")
        box.press("Enter")
        box.blur()
        try:
            stack.probe.wait_state(
                lambda st: abs(st.w_threshold - value) < 0.06,
                f"the threshold {value:.1f}",
                timeout_s=8.0,
            )
            break
        except AssertionError:
            if attempt == 2:
                raise
    h.open_tab(page, "Drive")


def pitch_until(page: Any, stack: Stack, stop) -> int:
    """Click Pitch + (10° steps) until ``stop(state)``; the number of clicks."""
    h.choose(page, "Step (°)", "10")
    for k in range(1, 13):
        before = stack.probe.state.target_heading
        h.button(page, "Pitch +").click(force=True)
        stack.probe.wait_state(lambda s, b=before: s.target_heading != b, "the pitch jog")
        stack.probe.wait_state(lambda s: s.tracking_error_m < 0.004, "the capsule to follow", 30.0)
        if stop(stack.probe.state):
            return k
    raise AssertionError("the pitch jogs never reached the wanted pose")


def test_heading_jogs_into_the_wrist_singularity_are_refused(page: Any, stack: Stack) -> None:
    """Pitching the hover's heading toward horizontal +y lowers w; with the threshold at 15
    the gate refuses the jog that would cross it, with its reason and w."""
    go_home(page, stack)
    set_threshold(page, stack, 15.0)
    try:
        h.choose(page, "Step (°)", "10")
        refused = page.locator("li", has_text="Pitch +")
        for _ in range(12):
            before = stack.probe.state.target_heading
            h.button(page, "Pitch +").click(force=True)
            h.wait_for(
                lambda before=before: (
                    refused.count() > 0 or stack.probe.state.target_heading != before
                ),
                "the heading jog's outcome",
            )
            if refused.count():
                break
            stack.probe.wait_state(lambda s: s.tracking_error_m < 0.004, "settled", 30.0)
        text = refused.first.text_content()
        assert "gate" in text, text
        assert "w now" in text, text
        # The refusal is also notified in the tab, with the gate's reason.
        notice = page.locator(".mantine-Notification-root", has_text="Refused: jog Pitch +")
        assert notice.count() >= 1
        tilt = math.degrees(math.acos(-stack.probe.state.target_heading[2]))
        assert 5.0 < tilt < 90.0, f"refused only after {tilt:.0f}° of tilt"
    finally:
        set_threshold(page, stack, 2.0)
    go_home(page, stack)


def test_a_preset_runs_and_its_progress_bar_advances(page: Any, stack: Stack) -> None:
    go_home(page, stack)
    h.open_tab(page, "Presets")
    h.choose(page, "Maneuver", "heading")
    h.button(page, "Start preset").click()
    stack.probe.wait_state(lambda s: s.preset_state is proto.PresetState.RUNNING, "the preset")
    bar = page.get_by_role("progressbar").first

    def progress() -> float:
        return float(bar.get_attribute("aria-valuenow") or 0.0)

    first = h.wait_for(lambda: progress() > 0.0 and progress(), "the progress bar to start")
    h.wait_for(lambda: progress() > first + 3.0, "the progress bar to advance", timeout_s=30.0)
    assert stack.probe.state.preset_progress > 0.0
    h.button(page, "Stop preset").click()
    stack.probe.wait_state(lambda s: s.preset_state is not proto.PresetState.RUNNING, "the stop")
    go_home(page, stack)


def test_estop_freezes_the_arm(page: Any, stack: Stack) -> None:
    go_home(page, stack)
    for _ in range(3):  # set the arm moving
        h.button(page, "+Z").click()
    h.button(page, "E-STOP").click()
    stopped = stack.probe.wait_state(lambda s: s.estop, "the e-stop")
    page.get_by_text("E-STOP engaged").wait_for()
    time.sleep(0.3)
    t0 = stack.probe.state.t
    time.sleep(1.5)
    qs = np.array([s.q for s in stack.probe.since(t0)])
    assert len(qs) > 20, "too few states while stopped"
    assert np.abs(qs - qs[0]).max() < 1e-9, "q moved under the e-stop"
    assert stopped.estop
    # Motion is refused while stopped, and shows as such.
    h.button(page, "+Z").click()
    page.locator("li", has_text="jog +Z").first.wait_for()
    h.button(page, "Reset").click()
    stack.probe.wait_state(lambda s: not s.estop, "the reset")


def test_a_second_tab_without_the_lease_cannot_command(
    browser: Any, page: Any, stack: Stack
) -> None:
    holder = h.take_control(page, stack.probe)
    observer = h.open_console(browser, stack.url)
    try:
        observer.get_by_text(f"lease held by {holder}").wait_for()
        plus_z = h.button(observer, "+Z")
        assert plus_z.is_disabled()
        assert h.button(observer, "Reset").is_disabled()
        before = stack.probe.state.target_position
        plus_z.dispatch_event("click")  # a disabled button sends nothing
        time.sleep(1.0)
        assert stack.probe.state.target_position == before
        # The observer still sees the live state: its applied-state line keeps changing.
        line = observer.get_by_text("applied state #")
        first = line.text_content()
        h.wait_for(lambda: line.text_content() != first, "the observer's view to update")
        # ... and it cannot take the lease while it is held.
        h.button(observer, "Take control").click()
        observer.locator(".mantine-Notification-root", has_text="Refused: take control").wait_for()
        assert stack.probe.state.lease == holder
    finally:
        observer.close()


@pytest.mark.skipif(
    not os.environ.get("MAGCAP_SCREENSHOT"), reason="set MAGCAP_SCREENSHOT=1 to refresh it"
)
def test_screenshot_for_the_readme(page: Any, stack: Stack, tmp_path: Path) -> None:
    """Drive a little and take the README's screenshot, ``assets/console.png``.

    Opt-in (``MAGCAP_SCREENSHOT=1 pytest tests/browser -k screenshot``): it rewrites a tracked
    file and takes most of a minute.
    """
    page.set_viewport_size({"width": 1400, "height": 900})
    go_home(page, stack)
    h.choose(page, "Step (°)", "10")
    for _ in range(3):  # tilt the heading: the magnet turns, the field lines bend
        h.button(page, "Pitch +").click()
        page.wait_for_timeout(700)
    h.choose(page, "Step (mm)", "5")
    for _ in range(2):
        h.button(page, "+Y").click()
        page.wait_for_timeout(700)
    page.wait_for_timeout(4000)
    h.open_tab(page, "Gate")
    page.wait_for_timeout(3000)
    out = tmp_path / "console.png"
    page.screenshot(path=str(out))
    assert out.stat().st_size > 50_000
    (h.ROOT / "assets" / "console.png").write_bytes(out.read_bytes())
    go_home(page, stack)


def _preview_codes(page: Any) -> dict[str, str]:
    """The gate preview's verdict per jog button, as the page shows it."""
    spans = page.locator("#magcap-preview span[data-label]")
    return {
        spans.nth(i).get_attribute("data-label"): spans.nth(i).get_attribute("data-code")
        for i in range(spans.count())
    }


def test_the_gate_preview_marks_the_buttons_before_a_click(page: Any, stack: Stack) -> None:
    """With the threshold just above the current target's predicted w, the buttons that
    would lower w show "would be refused" (and clicking one is refused); one that would raise
    it shows allowed, and clicking it moves the target."""
    go_home(page, stack)
    # Pitch away from the hover until w is well below the ceiling (0.9 × the home pose's w).
    pitch_until(page, stack, lambda s: s.w_hold < 0.8 * s.w_threshold_max)
    stack.probe.wait_state(lambda s: True, "a fresh state")
    threshold = round(stack.probe.state.w_hold + 0.3, 1)
    set_threshold(page, stack, threshold)
    try:
        codes = h.wait_for(
            lambda: (c := _preview_codes(page)) and "refused" in c.values() and c,
            "a button marked would be refused",
            timeout_s=h.ACTION_TIMEOUT_S,
        )
        assert len(codes) == 12, codes
        assert "would be refused" in page.locator("#magcap-preview").text_content()
        # The preview is up to 0.25 s old and the arm's noise moves the gate's basis: a
        # button marked refused is clicked, from a fresh preview, until one click is refused.
        for attempt in range(3):
            codes = h.wait_for(
                lambda: (c := _preview_codes(page)) and "refused" in c.values() and c,
                "a button marked would be refused",
                timeout_s=h.ACTION_TIMEOUT_S,
            )
            refused = next(label for label, code in codes.items() if code == "refused")
            before = stack.probe.state.target_position, stack.probe.state.target_heading
            h.button(page, refused).click(force=True)
            notice = page.locator(".mantine-Notification-root", has_text=f"Refused: jog {refused}")
            try:
                notice.wait_for(timeout=5_000)
                break
            except Exception:
                if attempt == 2:
                    raise
        now = stack.probe.state
        assert (now.target_position, now.target_heading) == before
        # Likewise an allowed one (preferring "ok" to "near", the gate's edge), from a fresh
        # preview, until one click moves the target.
        for attempt in range(3):
            codes = h.wait_for(
                lambda: (
                    (c := _preview_codes(page))
                    and any(code in ("ok", "near") for code in c.values())
                    and c
                ),
                "a button marked allowed",
                timeout_s=h.ACTION_TIMEOUT_S,
            )
            allowed = sorted(
                (label for label, code in codes.items() if code in ("ok", "near")),
                key=lambda label, codes=codes: codes[label] != "ok",
            )
            before = stack.probe.state.target_position, stack.probe.state.target_heading
            h.button(page, allowed[0]).click(force=True)
            try:
                stack.probe.wait_state(
                    lambda st, before=before: (st.target_position, st.target_heading) != before,
                    f"the allowed jog {allowed[0]} to move the target",
                    timeout_s=10.0,
                )
                break
            except AssertionError:
                if attempt == 2:
                    raise
    finally:
        set_threshold(page, stack, 2.0)
    go_home(page, stack)
