"""``python -m app.training``: the records exported as CSV and read back, and a trainee's
offline report (HTML with the CUSUM and trend PNGs; the trainee's id escaped)."""

from __future__ import annotations

import csv
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sim.training.records import COLUMNS, TrainingStore

ROOT = Path(__file__).resolve().parents[2]
ODD = "<b>Robert'); DROP TABLE attempts;-- $\\frac{$"


def run(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "app.training", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip


@pytest.fixture
def db(tmp_path: Path) -> Path:
    path = tmp_path / "t.sqlite"
    with TrainingStore(path) as store:
        outcomes = [False, False, True] + [True] * 15  # two failures, then sixteen passes
        for k, passed in enumerate(outcomes):
            a = store.start_attempt(ODD, "compass", k, settings={"speed": 1.0})
            store.finish_attempt(a, "passed" if passed else "failed", completed=passed,
                                 time_s=60.0 - k, score=40.0 + 2 * k,
                                 metrics={"path_length_m": 0.5, "refusals": 1})  # fmt: skip
        store.start_attempt(ODD, "numbers", 0)  # killed mid-attempt: listed, not a trial
        store.start_attempt("bob", "compass", 0)
    return path


def test_export_writes_every_attempt_as_csv(db: Path, tmp_path: Path) -> None:
    done = run("export", "--csv", "--db", str(db))
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(io.StringIO(done.stdout)))
    assert list(rows[0]) == list(COLUMNS) and len(rows) == 20
    assert rows[0]["trainee"] == ODD and rows[0]["status"] == "failed"
    assert rows[0]["completed"] == "0" and rows[2]["completed"] == "1"
    assert (
        rows[0]["time_s"] == "60.0" and rows[18]["time_s"] == "" and rows[18]["drill"] == "numbers"
    )
    assert '"path_length_m": 0.5' in rows[0]["metrics"]
    out = tmp_path / "bob.csv"
    assert (
        run("export", "--csv", "--db", str(db), "--trainee", "bob", "--out", str(out)).returncode
        == 0
    )
    assert len(list(csv.DictReader(out.open()))) == 1


def test_the_report_has_the_learning_curve_and_trends_offline(db: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    done = run("report", "--trainee", ODD, "--out", str(out), "--db", str(db))
    assert done.returncode == 0, done.stderr
    page = (out / "index.html").read_text()
    assert "&lt;b&gt;Robert&#x27;); DROP TABLE attempts;-- $\\frac{$" in page
    assert "<b>Robert" not in page
    # Two failures (+2 · 0.854756 = 1.709512), then sixteen passes (−16 · 0.145244 = −2.323904):
    # the curve ends at −0.614392, above h0 = −1.921429.
    assert "18 trials, 16 passed: not yet proficient" in page
    for png in ("compass_cusum.png", "compass_trends.png"):
        assert f"src='{png}'" in page and (out / png).stat().st_size > 5_000
    assert "http" not in page, "nothing to fetch: readable offline"
    assert "numbers" in page and "started" in page


def test_a_missing_records_file_is_said(tmp_path: Path) -> None:
    done = run("export", "--csv", "--db", str(tmp_path / "none.sqlite"))
    assert done.returncode == 2 and "no records file" in done.stderr
