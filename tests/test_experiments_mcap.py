"""``python -m sim.experiments NAME --mcap``: each run also as MCAP with Foxglove's schemas."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.server.mcap_reading import read, world_pose


def test_an_experiment_writes_its_run_as_mcap(tmp_path: Path) -> None:
    from sim.arm.model import ArmMagnet
    from sim.params import load_params

    run = subprocess.run(
        [sys.executable, "-m", "sim.experiments", "heading", "--out", str(tmp_path),
         "--field", "dipole", "--seed", "2", "--settle-s", "2", "--mcap"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    files = sorted((tmp_path / "runs").glob("*.mcap"))
    assert len(files) == 1
    rec = read(files[0])
    assert rec.schemas == {
        "/joint_states": "foxglove.JointStates",
        "/tf": "foxglove.FrameTransforms",
        "/experiment/metrics": "magcap.ExperimentTick",
    }
    meta = rec.metadata["magcap.experiment"]
    assert meta["experiment"] == "heading" and json.loads(meta["settings"])["seed"] == 2
    ticks = [m for _, m, _ in rec.messages["/experiment/metrics"]]
    assert len(ticks) == len(rec.messages["/joint_states"]) == len(rec.messages["/tf"])
    # The same run as metrics.json's: its mean position error, from the file's ticks.
    mean_mm = 1e3 * np.mean([t["position_error_m"] for t in ticks])
    assert mean_mm == pytest.approx(metrics["position_error_mm_mean"], rel=1e-9)
    assert min(t["w"] for t in ticks) == pytest.approx(metrics["w_min"], rel=1e-12)
    # The frame tree puts the magnet where the arm's kinematics do.
    arm = ArmMagnet(load_params())
    for (_, joints, _), (_, tf, _) in list(
        zip(rec.messages["/joint_states"], rec.messages["/tf"], strict=True)
    )[::50]:
        pose = arm.magnet_pose(np.array([j.position for j in joints.joints]))
        pos, rot = world_pose(tf.transforms, "magnet")
        np.testing.assert_allclose(pos, pose.position_m, atol=1e-12)
        np.testing.assert_allclose(rot[:, 2], pose.dipole, atol=1e-12)
