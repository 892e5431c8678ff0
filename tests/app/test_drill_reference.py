"""The expert's reference the console reads: the shipped file (``python -m sim.experiments
drills``'s output), a seed's run or seed 0's, and no reference from an unreadable file."""

from __future__ import annotations

import json
from pathlib import Path

from app.drill_reference import DEFAULT_REFERENCE, DrillReference
from sim.training.drills import SPECS, DrillName


def test_the_shipped_reference_has_a_passed_run_of_each_drill_within_its_limit() -> None:
    reference = DrillReference.load()
    data = json.loads(DEFAULT_REFERENCE.read_text())
    for name in DrillName:
        run = reference.of(name, 0)
        assert run is not None and run.passed and 0.0 < run.time_s < SPECS[name].limit_s
        assert run.time_s == data[f"drill_reference_{name.value}_s"], "the bench key's value"


def test_a_seed_without_a_run_falls_back_to_seed_0(tmp_path: Path) -> None:
    runs = [{"seed": 0, "passed": True, "time_s": 40.0, "score": 80.0},
            {"seed": 2, "passed": False, "time_s": 60.0, "score": 20.0}]  # fmt: skip
    path = tmp_path / "metrics.json"
    path.write_text(json.dumps({"compass": runs}))
    reference = DrillReference.load(path)
    assert reference.of("compass", 2).time_s == 60.0 and not reference.of("compass", 2).passed
    assert reference.of("compass", 7).seed == 0
    assert reference.of("numbers", 0) is None


def test_an_unreadable_file_gives_no_reference(tmp_path: Path) -> None:
    for text in ("not json", '{"compass": [{"seed": "x"}]}', "[]"):
        path = tmp_path / "bad.json"
        path.write_text(text)
        assert DrillReference.load(path).runs == {}, text
    assert DrillReference.load(tmp_path / "missing.json").runs == {}
