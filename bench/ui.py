"""Figures of the browser console: click-to-page latency and the rate the page applies state.

Starts the real backend (``python -m server``) and console (``python -m app``) on free
loopback ports, opens the console in Debian's Chromium (headless, software rendering) and
measures inside the page, so that Playwright's own round trips do not count:

- ``jog_to_state_ms_p50`` (p90 too): from a click on ``+Z`` (a DOM click, as a mouse click
  would fire it) to the page showing the new target in its applied-state line: console GUI
  event → Zenoh query → backend gate and target → ``magcap/state`` → console → websocket →
  DOM. Target ≤ 150 ms. A click whose target does not reach the page in 5 s, or whose target
  on the page is not the backend's, counts in ``jog_to_state_misses``, and ``ui_error`` says
  where it stopped (a dropped websocket, for one, costs the tab its lease).
- ``ui_state_hz``: how many distinct states the page applies per second (its applied-state
  line changing; the console applies only new content), target ≥ 20; ``ui_backend_state_hz``
  is the backend's rate of new content for comparison, and ``ui_state_hz_no_webgl`` the same
  count with the 3D canvas hidden: what the console delivers when the browser's WebGL
  (software-rendered here) is not the limit.

- ``mouse_click_to_target_ms_p50`` (p90 too): a real mouse click (Playwright's ``page.mouse``,
  through the browser's input pipeline, which waits on the page's frames) on the drive pad's
  ``Up`` / ``Down`` in the camera layout (the 3D view hidden, as an operator drives by camera)
  → the target changing on ``magcap/state`` at the bench's own subscriber (its arrival time),
  timed from just before the click. Target ≤ 250 ms in headless Chromium's software rendering.
  ``mouse_click_to_target_ms_p50_3d`` is the same click with the 3D view shown, for comparison.

Without Chromium or Playwright the figures are None and ``ui_skipped`` says why.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

JOG_SAMPLES = 15
RATE_WINDOW_S = 5.0

# Clicks the button labelled `label`; resolves with the ms until the applied-state line shows a
# target other than the one before the click, or with null and what the page showed after 5 s
# (and `lateMs`, when the target came within 15 s more: a late click, not a lost one).
_JOG_JS = """
async (label) => {
  const line = () => document.getElementById('magcap-applied')?.textContent ?? '';
  const target = () => line().split('target')[1] ?? '';
  const button = [...document.querySelectorAll('button')]
    .find(b => b.textContent.trim() === label);
  if (!button) return {ms: null, why: `no button ${label}`};
  const before = target(), seqBefore = line();
  return await new Promise((resolve) => {
    const t0 = performance.now();
    // A target, not its absence: while viser rebuilds the panel (a reconnected socket) the
    // line is gone, which is no new target.
    const moved = () => { const now = target(); return now !== '' && now !== before; };
    const done = () => {
      if (moved()) { observer.disconnect(); resolve({ms: performance.now() - t0}); }
    };
    const observer = new MutationObserver(done);
    observer.observe(document.body, {subtree: true, childList: true, characterData: true});
    setTimeout(() => {
      // A miss; keep watching 15 s more to tell a late target from one that never comes.
      observer.disconnect();
      // How late this timer fired says whether the page's main thread itself was stalled.
      const miss = {ms: null, why: 'no change in 5 s', disabled: button.disabled,
                    timerLateMs: performance.now() - t0 - 5000,
                    lineMoved: line() !== seqBefore, before, after: target(), lateMs: null,
                    leaseShown: document.getElementById('magcap-lease-id')?.textContent ?? null};
      const late = new MutationObserver(() => {
        if (moved()) { late.disconnect(); miss.lateMs = performance.now() - t0; }
      });
      late.observe(document.body, {subtree: true, childList: true, characterData: true});
      setTimeout(() => { late.disconnect(); resolve(miss); }, 15000);
    }, 5000);
    button.click();
  });
}
"""

# Counts the distinct applied states (their seq numbers) the page shows during `ms`.
_RATE_JS = """
async (ms) => {
  const seq = () => (document.getElementById('magcap-applied')?.textContent ?? '')
    .match(/#(\\d+)/)?.[1];
  let last = seq(), changes = 0;
  const observer = new MutationObserver(() => {
    const now = seq();
    if (now !== last) { last = now; changes++; }
  });
  observer.observe(document.body, {subtree: true, childList: true, characterData: true});
  await new Promise(r => setTimeout(r, ms));
  observer.disconnect();
  return changes / (ms / 1000);
}
"""

KEYS = {
    "jog_to_state_ms_p50": "click on +Z/−Z to the new target in the page's applied state [ms]",
    "jog_to_state_ms_p90": "the same, 90th percentile [ms]",
    "jog_to_state_misses": "clicks whose new target did not reach the page within 5 s",
    "ui_state_hz": "distinct states of new content the page applies per second [Hz]",
    "ui_backend_state_hz": "state of new content the backend published meanwhile [Hz]",
    "ui_state_hz_no_webgl": "ui_state_hz with the 3D canvas hidden [Hz]",
    "mouse_click_to_target_ms_p50": "real mouse click on a drive pad button, camera layout, "
    "to the new target at a magcap/state subscriber [ms]",
    "mouse_click_to_target_ms_p90": "the same, 90th percentile [ms]",
    "mouse_click_to_target_ms_p50_3d": "the same click with the 3D view shown [ms]",
}
MOUSE_SAMPLES = 9
MOUSE_WAIT_S = 5.0


def _skipped(reason: str) -> dict[str, Any]:
    return {**dict.fromkeys(KEYS), "ui_skipped": reason}


def run() -> dict[str, Any]:
    try:
        from playwright.sync_api import sync_playwright

        from tests.browser import harness as h
    except ImportError as exc:
        return _skipped(f"playwright missing: {exc}")
    if shutil.which(h.CHROMIUM) is None:
        return _skipped(f"{h.CHROMIUM} not installed")

    from tests.browser.conftest import start_stack, stop_stack

    with tempfile.TemporaryDirectory(prefix="magcap-bench-ui-") as tmp:
        stack = start_stack(Path(tmp), client_id="console-bench")
        try:
            with sync_playwright() as pw:
                browser = h.launch_browser(pw)
                try:
                    return _measure(h, browser, stack)
                finally:
                    browser.close()
        finally:
            stop_stack(stack)


def _measure(h: Any, browser: Any, stack: Any) -> dict[str, Any]:
    """Every key of :data:`KEYS`; a measurement that fails leaves its keys null and says why
    in ``ui_error`` (the others still report)."""
    out: dict[str, Any] = dict.fromkeys(KEYS)
    errors: list[str] = []
    page = h.open_console(browser, stack.url)
    tab_id = h.take_control(page, stack.probe)
    page.wait_for_timeout(1000)  # let the first plots and readouts settle

    try:
        count0, t0 = stack.probe.count, time.monotonic()
        ui_hz = page.evaluate(_RATE_JS, int(RATE_WINDOW_S * 1000))
        backend_hz = (stack.probe.count - count0) / (time.monotonic() - t0)
        out.update(ui_state_hz=round(ui_hz, 1), ui_backend_state_hz=round(backend_hz, 1))
    except Exception as exc:  # noqa: BLE001 - reported; the jogs are measured anyway
        errors.append(f"rate: {type(exc).__name__}: {exc}")

    latencies, misses = [], []
    for k in range(JOG_SAMPLES):
        # Alternate up and down so that the capsule stays put on average.
        label = "+Z" if k % 2 == 0 else "-Z"
        target_before = stack.probe.state.target_position
        result = page.evaluate(_JOG_JS, label)
        moved = stack.probe.state.target_position != target_before
        if result.get("ms") is not None and moved:
            latencies.append(result["ms"])
        elif result.get("ms") is not None:
            misses.append(f"{label}: the page showed a target the backend does not have")
        else:
            # Where did it stop: the backend's target (probe) says whether the jog got there;
            # the lease and the tab id the page shows, whether the tab is still the one that
            # took control (a dropped websocket comes back as a new tab, without the lease:
            # tests/browser/test_reconnect.py).
            misses.append(
                f"{label}: {result.get('why')}, "
                + (
                    f"late: shown after {result['lateMs']:.0f} ms"
                    if result.get("lateMs") is not None
                    else "lost: not shown within 20 s"
                )
                + f" (page's 5 s timer fired {result.get('timerLateMs', 0):.0f} ms late, "
                f"button disabled: {result.get('disabled')}, "
                f"page state moving: {result.get('lineMoved')}, backend target changed: "
                f"{moved}, lease: {stack.probe.state.lease == tab_id}, "
                f"holder shown: {result.get('leaseShown')!r} (was {tab_id!r}))"
            )
        page.wait_for_timeout(300)
    out["jog_to_state_misses"] = len(misses)
    if misses:
        errors.append("jog: " + "; ".join(misses))
    if len(latencies) >= JOG_SAMPLES // 2:
        latencies.sort()
        out["jog_to_state_ms_p50"] = round(statistics.median(latencies), 1)
        out["jog_to_state_ms_p90"] = round(latencies[int(0.9 * (len(latencies) - 1))], 1)

    try:
        out["mouse_click_to_target_ms_p50_3d"] = _p(_mouse_clicks(h, page, stack, 5), 50)
        h.button(page, "Drive by camera").click(force=True)
        h.button(page, "Show 3D view").wait_for()
        page.wait_for_timeout(1000)
        clicks = _mouse_clicks(h, page, stack, MOUSE_SAMPLES)
        out["mouse_click_to_target_ms_p50"] = _p(clicks, 50)
        out["mouse_click_to_target_ms_p90"] = _p(clicks, 90)
        h.button(page, "Show 3D view").click(force=True)
        h.button(page, "Drive by camera").wait_for()
    except Exception as exc:  # noqa: BLE001
        errors.append(f"mouse click: {type(exc).__name__}: {exc}")

    try:
        page.evaluate(
            "() => document.querySelectorAll('canvas').forEach(c => c.style.display = 'none')"
        )
        page.wait_for_timeout(500)
        out["ui_state_hz_no_webgl"] = round(page.evaluate(_RATE_JS, int(RATE_WINDOW_S * 1000)), 1)
    except Exception as exc:  # noqa: BLE001
        errors.append(f"rate without WebGL: {type(exc).__name__}: {exc}")
    if errors:
        out["ui_error"] = "; ".join(errors)
    return out


def _p(samples: list[float], q: int) -> float | None:
    if len(samples) < 3:
        return None
    samples = sorted(samples)
    if q == 50:
        return round(statistics.median(samples), 1)
    return round(samples[int(q / 100 * (len(samples) - 1))], 1)


def _mouse_clicks(h: Any, page: Any, stack: Any, n: int) -> list[float]:
    """``n`` real mouse clicks on Up / Down (alternating: the capsule stays put on average);
    each one's ms from just before the click to the target's change at the probe."""
    out = []
    for k in range(n):
        x, y = h.center(h.button(page, "Up" if k % 2 == 0 else "Down"))
        page.mouse.move(x, y)
        page.wait_for_timeout(300)
        t0 = time.monotonic()
        page.mouse.click(x, y)
        end = t0 + MOUSE_WAIT_S
        while not (moves := stack.probe.target_moves(t0)) and time.monotonic() < end:
            time.sleep(0.002)
        if moves:
            out.append(1e3 * (moves[0][0] - t0))
        page.wait_for_timeout(600)  # the capsule follows; the next click starts from rest
    return out


if __name__ == "__main__":
    print(run())
