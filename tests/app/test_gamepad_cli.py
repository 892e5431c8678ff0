"""``python -m app.gamepad`` (and ``python -m app --gamepad``) as an operator starts it: typed
errors without a traceback, and a clear wait when no controller is plugged in."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.server.harness import ROOT, free_port

pytestmark = pytest.mark.timeout(120)
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy"}


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
        timeout=60,
    )  # fmt: skip


@pytest.mark.parametrize("prefix", [("app.gamepad",), ("app", "--gamepad")])
def test_a_bad_mapping_file_is_named_without_a_traceback(prefix: tuple[str, ...], tmp_path: Path):
    bad = tmp_path / "pad.toml"
    bad.write_text("[shaping]\nexpo = 3\n")
    run = _run(*prefix, "--mapping", str(bad))
    assert run.returncode == 2
    assert f"{bad}: shaping.expo: expected a number in [0, 1], got 3" in run.stderr
    assert "Traceback" not in run.stderr


def test_a_bad_client_id_is_refused() -> None:
    run = _run("app.gamepad", "--client-id", "has space")
    assert run.returncode == 2 and "Traceback" not in run.stderr and "has space" in run.stderr


def test_no_controller_waits_and_says_so_then_stops_cleanly() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.gamepad", "--zenoh-port", str(free_port())],
        cwd=ROOT, env=ENV, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    seen: list[str] = []
    # Line by line until the wait is said (imports alone take seconds on a loaded machine).
    while not any("no game controller found" in line for line in seen):
        line = proc.stderr.readline()
        assert line, f"exited early: {''.join(seen)}"
        seen.append(line)
    time.sleep(1.0)
    assert proc.poll() is None, "".join(seen)  # still waiting
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=90)  # a hang detector (a loaded machine is slow)
    err = "".join(seen) + rest
    assert proc.returncode == 0, err
    assert "no game controller found: waiting for one to be plugged in" in err
    assert "scouting/multicast/enabled=false" in err
    assert "Traceback" not in err
