"""The robustness sweep: grid, outputs on a tiny grid, its command line, and its executors.

The Dask tests run the tiny grid on real clusters of process workers on 127.0.0.1 (one the
executor starts, one the test starts and passes to the command line by address) and compare
each run's metrics with the local executor's, bit for bit: the runs are seeded and each worker
runs one thread, so only the wall-clock columns may differ.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from sim.experiments.executor import ExecutorConfig, ExecutorKind
from sim.experiments.sweep import (
    FULL,
    METRIC_COLUMNS,
    QUICK,
    RunSpec,
    grid_specs,
    run_sweep,
)
from tests.dask_harness import loopback_cluster, worker_pids

#: Columns that depend on the machine's load, not on the run.
WALL_COLUMNS = ("wall_seconds", "realtime_factor")
#: The tiny grid: RCM, short, 2 s settling, at 30 and 90 Hz (2 runs).
TINY = ("--quick", "--maneuvers", "rcm", "--settle-s", "2")


def _tiny_specs() -> list[RunSpec]:
    return grid_specs({**QUICK, "maneuver": ("rcm",)}, seeds=1, settle_s=2.0, short=True)


def _metrics(rows: list[dict]) -> dict[tuple, dict]:
    """Per run (its spec), the metrics that must not depend on the executor."""
    spec_keys = tuple(RunSpec.__dataclass_fields__)
    keep = [c for c in METRIC_COLUMNS if c not in WALL_COLUMNS]
    return {tuple(r[k] for k in spec_keys): {c: r[c] for c in keep} for r in rows}


def _sweep(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim.experiments", "sweep", *args], capture_output=True, text=True
    )


def test_full_grid_size_and_order() -> None:
    specs = grid_specs(FULL, seeds=3, settle_s=20.0, short=False)
    assert len(specs) == 3 * 3 * 3 * 2 * 3 * 2
    assert len(set(specs)) == len(specs)
    # The cylinder runs (~7× slower) go first, so no long run starts last.
    n_cyl = sum(s.field == "cylinder" for s in specs)
    assert all(s.field == "cylinder" for s in specs[:n_cyl])


@pytest.fixture(scope="module")
def local_rows() -> list[dict]:
    """The tiny grid on the local executor (two processes)."""
    rows = run_sweep(_tiny_specs(), ExecutorConfig(ExecutorKind.LOCAL, workers=2))
    assert len(rows) == 2 and all(r["error"] == "" for r in rows)
    return rows


def test_a_failing_run_is_reported_with_its_spec(capfd) -> None:
    bad = RunSpec("no-such-maneuver", 30.0, 0.5, "dipole", 25.0, 0, 0.0, True)
    good = _tiny_specs()[0]
    rows = run_sweep([bad, good], ExecutorConfig(workers=1))
    failed = [r for r in rows if r["error"]]
    assert len(failed) == 1 and failed[0]["maneuver"] == "no-such-maneuver"
    assert failed[0]["error"] == "KeyError: 'no-such-maneuver'"
    assert "MANEUVER_KWARGS" in failed[0]["traceback"]  # where it failed
    assert all(math.isnan(failed[0][c]) for c in METRIC_COLUMNS)
    ok = [r for r in rows if not r["error"]]  # the other run is kept
    assert len(ok) == 1 and ok[0]["position_error_mm_mean"] > 0
    assert f"{bad!r}: KeyError" in capfd.readouterr().err  # reported with its spec as it fails


def test_dask_local_cluster_gives_the_local_metrics(local_rows) -> None:
    # No address: the executor starts a LocalCluster of 2 process workers on 127.0.0.1.
    rows = run_sweep(_tiny_specs(), ExecutorConfig(ExecutorKind.DASK, workers=2))
    assert all(r["error"] == "" for r in rows)
    assert _metrics(rows) == _metrics(local_rows)  # bit-identical
    assert {r["worker"] for r in rows}.isdisjoint({r["worker"] for r in local_rows})


def test_cli_on_a_running_scheduler_gives_the_local_metrics(tmp_path: Path, local_rows) -> None:
    with loopback_cluster(2) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        run = _sweep("--out", str(tmp_path), *TINY, "--executor", "dask", "--address", address)
        assert run.returncode == 0, run.stderr
        pids = worker_pids(cluster)
    assert "2/2 runs" in run.stderr and "100.0%" in run.stderr
    rows = json.loads((tmp_path / "results.json").read_text())["results"]
    assert {int(r["worker"].rsplit(":", 1)[1]) for r in rows} <= pids  # ran on that cluster
    assert _metrics(rows) == _metrics(local_rows)  # bit-identical, through JSON


def test_tiny_sweep_writes_its_outputs(tmp_path: Path) -> None:
    run = _sweep("--out", str(tmp_path), *TINY, "--workers", "2")
    assert run.returncode == 0, run.stderr
    assert "2/2 runs" in run.stderr and "100.0%" in run.stderr
    with (tmp_path / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2
    assert {float(r["localization_hz"]) for r in rows} == {30.0, 90.0}
    assert all(r["error"] == "" and float(r["position_error_mm_mean"]) > 0 for r in rows)
    payload = json.loads((tmp_path / "results.json").read_text())
    assert payload["runs"] == 2 and payload["failed"] == 0
    assert set(payload["by_factor"]) == {"localization_hz", "noise_mm", "field", "control_hz"}
    summary = (tmp_path / "summary.md").read_text()
    assert "Mean position error against localization_hz" in summary and "| rcm |" in summary
    assert (tmp_path / "factors.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--fields", "magnetic"], "--fields"),
        (["--rates", "fast"], "--rates"),
        (["--rates", "0.1"], "--rates"),
        (["--maneuvers", "loop"], "--maneuvers"),
        (["--seeds", "0"], "--seeds"),
        (["--address", "tcp://x:1"], "--address"),  # an address needs --executor dask
        (["--executor", "ray"], "--executor"),  # Ray is not offered
        (["--workers", "0"], "--workers"),
        (["--executor", "dask", "--connect-timeout-s", "0"], "--connect-timeout-s"),
    ],
)
def test_bad_arguments_exit_with_a_message(tmp_path: Path, args, needle) -> None:
    run = _sweep("--out", str(tmp_path), "--quick", *args)
    assert run.returncode == 2 and needle in run.stderr


def test_no_scheduler_at_the_address_exits_with_a_message(tmp_path: Path) -> None:
    import socket

    with socket.socket() as s:  # a free port that nothing listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    run = _sweep(
        "--out", str(tmp_path), *TINY, "--executor", "dask", "--address", address,
        "--connect-timeout-s", "2",
    )  # fmt: skip
    assert run.returncode == 2
    assert f"--executor dask at {address}: no scheduler" in run.stderr
    assert not (tmp_path / "results.csv").exists()
