"""``python -m sim.experiments drills``: the expert's reference passes compass on seed 0 within
its limit and writes its key; the expert's view of every marker on the phantom sees it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sim.camera import camera_pose
from sim.experiments.drills import main, marker_view
from sim.frames import quaternion_z_to
from sim.params import load_params
from sim.training.drills import DrillName, make_drill
from sim.training.markers import sighted


def test_the_compass_reference_passes_seed_0_and_writes_its_key(tmp_path: Path) -> None:
    assert main(["--out", str(tmp_path), "--drill", "compass", "--seeds", "1"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    (run,) = metrics["compass"]
    assert run["passed"] and run["found"] == 4 and run["seed"] == 0
    assert 10.0 < run["time_s"] < 60.0
    assert metrics["drill_reference_compass_s"] == run["time_s"]
    assert run["min_w_margin"] > 0.0 and run["refusals"] == 0


def test_the_experts_view_of_each_marker_sees_it() -> None:
    drill = make_drill(DrillName.NUMBERS, 0, load_params(), np.zeros(3))
    for marker in drill.markers:
        centre, heading = marker_view(drill, marker)
        pose = camera_pose(centre, quaternion_z_to(heading), drill.lens_offset_m)
        assert sighted(drill.scene, marker, pose), marker.number
        assert heading @ -marker.normal >= np.cos(np.radians(50.0)) - 1e-9
