"""The capsule camera in a real browser: the live view moves with the capsule, the exam
checklist advances when the capsule looks at a landmark (the stomach seen by the camera)."""

from __future__ import annotations

import base64
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server import protocol as proto
from sim.anatomy import default_stomach
from sim.camera import decode_jpeg
from tests.browser import harness as h
from tests.browser.conftest import Stack, start_stack, stop_stack

pytestmark = pytest.mark.timeout(420)
PROBE = "camera-probe"


@pytest.fixture(scope="module")
def camera_stack(log_dir: Path) -> Iterator[Stack]:
    s = start_stack(log_dir, "console-camera", ("--scene", "stomach"))
    token = s.probe.session.liveliness().declare_token(proto.alive_client_key(PROBE))
    yield s
    token.undeclare()
    stop_stack(s)


@pytest.fixture
def camera_page(browser: Any, camera_stack: Stack) -> Iterator[Any]:
    p = h.open_console(browser, camera_stack.url)
    yield p
    p.close()


def page_frame(page: Any) -> tuple[int, np.ndarray]:
    """The camera view's frame number and decoded image, as the page shows them."""
    seq, src = page.evaluate(
        "() => { const e = document.getElementById('magcap-camera');"
        " return e && e.tagName === 'IMG' ? [Number(e.dataset.seq), e.src] : [-1, ''] }"
    )
    if seq < 0:
        return seq, np.zeros((0, 0, 3))
    return seq, decode_jpeg(base64.b64decode(src.split(",", 1)[1])).astype(float)


def coarse(image: np.ndarray, block: int = 16) -> np.ndarray:
    """Mean brightness of ``block`` × ``block`` tiles: what moves when the view changes, not
    the mucosa's fine texture, which the hover's jitter already shifts by a pixel or two."""
    h, w = (image.shape[0] // block) * block, (image.shape[1] // block) * block
    gray = image[:h, :w].mean(axis=2)
    return gray.reshape(h // block, block, w // block, block).mean(axis=(1, 3))


def page_fractions(page: Any) -> dict[str, float]:
    """Each landmark's fraction seen, as the checklist shows it."""
    return page.evaluate(
        "() => Object.fromEntries([...document.querySelectorAll('.magcap-landmark')]"
        ".map(e => [e.dataset.landmark, Number(e.dataset.fraction)]))"
    )


def settled(stack: Stack) -> bool:
    """The capsule moved less than 1 mm over the last second of states (the hover's noise)."""
    latest = stack.probe.state
    if latest is None:
        return False
    recent = [np.asarray(s.capsule_position) for s in stack.probe.since(latest.t - 1.0)]
    if len(recent) < 20 or latest.t < 3.0:
        return False
    return float(np.ptp(np.array(recent), axis=0).max()) < 1e-3


def target(stack: Stack, position: np.ndarray, heading: np.ndarray) -> None:
    seq = time.monotonic_ns() // 1000
    cmd = proto.TargetCommand(
        client=PROBE,
        seq=seq,
        token=stack.probe.token,
        position=proto.vec3(position),
        heading=proto.vec3(heading),
    )
    reply = stack.probe.command(cmd)
    assert reply.accepted, reply.reason


def test_camera_view_moves_with_the_capsule_and_the_checklist_advances(
    camera_page: Any, camera_stack: Stack
) -> None:
    page, stack = camera_page, camera_stack
    stomach = default_stomach()
    h.wait_for(lambda: page_frame(page)[0] >= 0, "the camera image on the page", 60.0)
    labels = h.wait_for(
        lambda: page.evaluate(
            "() => [...document.querySelectorAll('.magcap-landmark')].map(e => e.dataset.landmark)"
        ),
        "the checklist",
        90.0,  # a hang detector: the first coverage report, then a slow UI tick, under load
    )
    assert labels == ["cardia", "fundus", "body", "angulus", "antrum", "pylorus"]
    assert stack.probe.take_lease(PROBE).accepted
    hover = stack.probe.wait_state(lambda s: s.tracking_error_m < 0.003, "hover", 60.0)
    home = np.asarray(hover.target_position)

    # At rest (the hover settled), consecutive frames differ little (the hover's jitter).
    h.wait_for(lambda: settled(stack), "the hover to settle", 90.0)
    seq0, rest0 = page_frame(page)
    jitter = 0.0  # mean change of the tiles' brightness between frames at rest
    for _ in range(3):
        seq, _ = page_frame(page)
        h.wait_for(lambda seq=seq: page_frame(page)[0] > seq, "a newer frame", 10.0)
        jitter = max(jitter, np.abs(coarse(page_frame(page)[1]) - coarse(rest0)).mean())
    before = page_fractions(page)
    assert before["pylorus"] < 0.05, before  # not seen from the hover looking down

    # Toward the pylorus, looking at it: the view changes, the checklist's pylorus grows.
    direction = stomach.pylorus_m - home
    target(stack, home + 0.4 * direction, direction / np.linalg.norm(direction))
    h.wait_for(
        lambda: page_fractions(page).get("pylorus", 0.0) > before["pylorus"] + 0.05,
        "the pylorus advancing on the checklist",
        90.0,
    )
    _, moved = page_frame(page)
    assert np.abs(coarse(moved) - coarse(rest0)).mean() > 2.0 * jitter + 2.0, jitter
    after = page_fractions(page)
    assert all(after[k] >= before[k] for k in before)  # coverage only accumulates
    timer = page.locator("#magcap-exam-timer").text_content() or ""
    assert timer.startswith("exam ")


def test_the_console_runs_the_auto_exam_and_shows_its_progress(
    camera_page: Any, camera_stack: Stack
) -> None:
    """Started from the Presets tab like the paper's maneuvers: the exam's phase, coverage and
    progress show in the panel and advance; the pause button pauses it and then resumes it."""
    page, probe = camera_page, camera_stack.probe
    if probe.token is not None:  # the camera test above held the lease from its probe
        probe.command(proto.LeaseCommand(client=PROBE, action="release", token=probe.token))
    h.take_control(page, probe)
    h.open_tab(page, "Presets")
    h.choose(page, "Maneuver", "auto-exam")

    def started() -> bool:
        # Refused ("still being built") until the planner, built at start-up, is ready.
        h.button(page, "Start preset").click()
        try:
            probe.wait_state(lambda s: s.exam is not None, "the exam", 5.0)
        except AssertionError:
            return False
        return True

    h.wait_for(started, "the exam to start (its planner is built at start-up)", 240.0)

    def shown() -> dict[str, Any] | None:
        return page.evaluate(
            "() => { const e = document.getElementById('magcap-exam-status');"
            " return e && {phase: e.dataset.phase, progress: Number(e.dataset.progress),"
            " text: e.textContent} }"
        )

    first = h.wait_for(
        lambda: (x := shown()) and x["phase"] == "touring" and x, "the exam touring", 60.0
    )
    assert "coverage" in first["text"] and "landmarks" in first["text"]
    h.wait_for(
        lambda: (x := shown()) and x["progress"] > first["progress"] + 0.02,
        "the exam's progress to advance",
        60.0,
    )
    h.button(page, "Pause preset").click()
    h.wait_for(lambda: (x := shown()) and x["phase"] == "paused", "the exam paused", 20.0)
    assert probe.state.exam is not None and probe.state.exam.phase is proto.ExamPhase.PAUSED
    h.button(page, "Resume preset").click()
    h.wait_for(lambda: (x := shown()) and x["phase"] != "paused", "the exam resumed", 20.0)
