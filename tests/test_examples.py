"""The runnable examples run and print what they promise."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from sim.params import load_params

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(name: str) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_physics_example() -> None:
    out = run("01_dipole_physics.py")
    assert "250.9 mm" in out and "0.123" in out


def test_levitate_example_lifts_the_capsule_and_holds_it_at_the_target() -> None:
    out = run("02_levitate.py")
    rows = [
        (float(m["t"]), float(m["height"]), float(m["error"]))
        for m in re.finditer(
            r"t = *(?P<t>\S+) s +height +(?P<height>\S+) mm +error +(?P<error>\S+)", out
        )
    ]
    assert len(rows) == 20, out
    floor_mm = load_params().scene.tank_min_m[2] * 1e3
    t, height, _ = rows[-1]
    assert t == pytest.approx(20.0)
    assert height > floor_mm + 50.0, out  # well off the floor
    assert all(e < 1.0 for _, _, e in rows[-5:]), out  # hovering within 1 mm of the target


def test_experiment_example_tracks_the_rcm_maneuver() -> None:
    out = run("04_experiment.py")
    m = re.search(r"mean error (?P<mean>\S+) mm .*max (?P<max>\S+) mm", out)
    assert m is not None, out
    assert 0.0 < float(m["mean"]) < 2.8  # the paper's figure, bettered in simulation
    assert float(m["mean"]) < float(m["max"]) < 10.0


def test_gate_example_refuses_then_accepts_the_way_back() -> None:
    out = run("03_gate.py")
    assert "REFUSED" in out and "reason:" in out and "jog back: accepted" in out
