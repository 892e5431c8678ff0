"""``python -m server --arm NAME`` / ``--arm-urdf FILE --arm-tip FRAME``: the real backend with
another arm publishes one joint angle per joint with their names, records them in MCAP, and
refuses a bad arm at start with one line (exit 2, no traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.arm.model import urdf_path
from sim.params import load_params
from tests.server.harness import ROOT, BackendProcess, Client, free_port
from tests.server.mcap_reading import read, world_pose

pytestmark = pytest.mark.timeout(300)

PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def test_the_panda_backend_publishes_seven_named_joints_and_records_them(tmp_path: Path) -> None:
    path = tmp_path / "panda.mcap"
    port = free_port()
    args = ["--arm", "panda", "--free-run", "--no-camera", "--record", str(path)]
    proc = BackendProcess(port, args, tmp_path / "backend.log").start()
    try:
        with Client(port, "watch", token=False) as c:
            # The first start compiles the kernels for 7 joints (the warm-up does the UR5's).
            state = c.wait_state(lambda s: s.t >= 2.0, 240.0)
    finally:
        assert proc.stop() == 0, proc.log()
    assert state.arm == "panda"
    assert list(state.joint_names) == PANDA_JOINTS
    assert len(state.q) == len(state.q_lower) == len(state.q_upper) == len(state.weights) == 7
    assert all(
        lo <= q <= hi for q, lo, hi in zip(state.q, state.q_lower, state.q_upper, strict=True)
    )
    rec = read(path)
    joints = [m for _, m, _ in rec.messages["/joint_states"]]
    assert joints and all([j.name for j in m.joints] == PANDA_JOINTS for m in joints)
    # The recorded frame tree reaches the magnet through the Panda's links.
    frames = [m.transforms for _, m, _ in rec.messages["/tf"]]
    with_magnet = next(f for f in reversed(frames) if any(t.child_frame_id == "magnet" for t in f))
    magnet, rot = world_pose(with_magnet, "magnet")
    assert np.isfinite(magnet).all() and abs(np.linalg.det(rot) - 1.0) < 1e-9
    assert any(t.child_frame_id == "panda_link7" for t in with_magnet)


def _server(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "server", "--port", "1", "--no-camera", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def _one_line_refusal(run: subprocess.CompletedProcess, *words: str) -> None:
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    for word in words:
        assert word in run.stderr, run.stderr


def test_an_unknown_arm_name_is_refused_by_the_command_line() -> None:
    _one_line_refusal(_server("--arm", "kuka"), "--arm", "invalid choice", "panda")


def test_a_bad_urdf_or_tip_is_refused_in_one_line(tmp_path: Path) -> None:
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>")
    _one_line_refusal(_server("--arm-urdf", str(broken), "--arm-tip", "a"), "does not parse")
    ur5 = str(urdf_path(load_params().arm))
    _one_line_refusal(_server("--arm-urdf", ur5, "--arm-tip", "nope"), "no frame 'nope'")
    _one_line_refusal(_server("--arm-urdf", ur5), "--arm-tip")
