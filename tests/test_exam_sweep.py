"""The exam sweep: the same per-run metrics on local processes and on a Dask LocalCluster of
process workers (a small grid: the stand-in stomach, two seeds, short exams), and its outputs."""

from __future__ import annotations

import io
import math

import pytest

from sim.experiments.exam import ExamSpec
from sim.experiments.exam_sweep import (
    RESULT_COLUMNS,
    run_sweep,
    specs_for,
    summary,
    write_outputs,
)
from sim.experiments.executor import ExecutorConfig, ExecutorKind


def _same(a, b) -> bool:
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    import os

    cache = tmp_path_factory.mktemp("cache")
    old = os.environ.get("MAGCAP_CACHE_DIR")
    os.environ["MAGCAP_CACHE_DIR"] = str(cache)  # workers inherit it
    specs = [ExamSpec(variant=-1, seed=s, settle_s=4.0, time_limit_s=6.0) for s in (0, 1)]
    try:
        local = run_sweep(
            specs, ExecutorConfig(ExecutorKind.LOCAL, workers=2), stream=io.StringIO()
        )
        bar = io.StringIO()
        dask = run_sweep(specs, ExecutorConfig(ExecutorKind.DASK, workers=2), stream=bar)
    finally:
        if old is None:
            os.environ.pop("MAGCAP_CACHE_DIR", None)
        else:
            os.environ["MAGCAP_CACHE_DIR"] = old
    return local, dask, bar.getvalue()


def test_dask_gives_the_local_metrics(grid) -> None:
    local, dask, _ = grid
    assert [r["error"] for r in local + dask] == [""] * 4
    for a, b in zip(local, dask, strict=True):
        assert (a["variant"], a["seed"]) == (b["variant"], b["seed"])
        diff = [k for k in RESULT_COLUMNS if not _same(a[k], b[k])]
        assert diff == [], diff
    # the seeds differ (noise), so the comparison is not of two copies of one number
    assert local[0]["position_error_mm_mean"] != local[1]["position_error_mm_mean"]
    assert local[0]["coverage_fraction"] > 0.05
    workers = {r["worker"] for r in dask}
    assert all(":" in w for w in workers)


def test_progress_and_outputs(grid, tmp_path) -> None:
    local, _, bar = grid
    assert "2/2 exams" in bar
    s = summary(local, 10.0, "2 local worker(s)")
    write_outputs(tmp_path, local, s, 1, 2)
    text = (tmp_path / "summary.md").read_text()
    assert f"{100 * s['coverage_worst']:.2f} %" in text
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("variant,seed,coverage_fraction")
    assert (tmp_path / "coverage.png").stat().st_size > 10_000


def test_specs_are_seed_major() -> None:
    specs = specs_for(3, 2)
    assert [(s.variant, s.seed) for s in specs] == [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
