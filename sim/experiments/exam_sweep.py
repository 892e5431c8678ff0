"""``python -m sim.experiments exam-sweep --out DIR --variants N --seeds K [--executor local|dask]
[--address tcp://...]``: the coverage exam over N stomach variants × K seeds.

Variants 0..N−1 (0 = the shipped phantom; v > 0 :meth:`sim.anatomy.StomachShape.variant`),
each run an independent :func:`sim.experiments.exam.run_exam` from a fresh simulation, on the
executor of :mod:`sim.experiments.executor` (local processes, or Dask distributed: a running
scheduler at ``--address`` or a local cluster on 127.0.0.1). Runs are submitted seed-major (every
variant's first seed, then the second ...), so that each variant's phantom and candidate views
are generated once, by the first run that needs them, and found in the cache
(:func:`sim.scenario.exam.scenes.cache_dir`) by the others. Each worker compiles or loads the
numba kernels once (:func:`sim.warmup.warm_up`) before its first run.

Outputs: ``results.csv`` (one row per run), ``results.json``, ``summary.md`` (mean and worst
coverage, per landmark, times, gate and wall figures, the sweep's wall time and real-time
factor) and ``coverage.png`` (per-run total and per-landmark coverage). The per-run metrics do
not depend on the executor; the wall times do.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from sim.experiments.exam import ExamSpec
from sim.experiments.executor import (
    ExecutorConfig,
    ExecutorError,
    Outcome,
    add_executor_arguments,
    executor_config,
    run_all,
)

LANDMARK_NAMES = ("cardia", "fundus", "body", "angulus", "antrum", "pylorus")
#: Per-run figures that do not depend on where the run executed.
RESULT_COLUMNS = (
    "coverage_fraction",
    *(f"coverage_{k}" for k in LANDMARK_NAMES),
    "time_to_90_s",
    "time_to_95_s",
    "time_to_97_s",
    "exam_seconds",
    "goals_met",
    "w_min",
    "w_below_threshold_s",
    "gate_refusals",
    "homings",
    "position_error_mm_mean",
    "wall_contacts",
    "wall_seconds",
    "min_wall_gap_mm",
    "left_lumen",
    "plans",
    "views_planned",
    "first_plan_total",
)
#: ... and those that do.
TIMING_COLUMNS = ("run_wall_s", "loop_wall_s", "realtime_factor")


def run_one(spec: ExamSpec) -> dict:
    """One exam's row (:data:`RESULT_COLUMNS` and :data:`TIMING_COLUMNS`). May raise."""
    from sim.experiments.exam import run_exam

    m = run_exam(spec)
    row = {k: m[k] for k in RESULT_COLUMNS if k in m}
    for name in LANDMARK_NAMES:
        row[f"coverage_{name}"] = m["landmark_coverage"].get(name, math.nan)
    row.update({k: m[k] for k in TIMING_COLUMNS})
    return row


def specs_for(variants: int, seeds: int, **spec_kw) -> list[ExamSpec]:
    """Seed-major: every variant's seed 0, then seed 1, ... (module docstring)."""
    return [ExamSpec(variant=v, seed=s, **spec_kw) for s in range(seeds) for v in range(variants)]


def result_row(outcome: Outcome[ExamSpec]) -> dict:
    row: dict = {"variant": outcome.spec.variant, "seed": outcome.spec.seed}
    row["worker"] = outcome.worker
    if outcome.ok:
        row.update(outcome.value)
        row["error"] = ""
    else:
        row.update({k: math.nan for k in (*RESULT_COLUMNS, *TIMING_COLUMNS)})
        row["error"] = str(outcome.failure)
    return row


def run_sweep(
    specs: list[ExamSpec], config: ExecutorConfig | None = None, *, stream: TextIO | None = None
) -> list[dict]:
    """Every spec on the executor of ``config``; rows sorted by (variant, seed)."""
    from sim.warmup import warm_up

    outcomes = run_all(run_one, specs, config, worker_setup=warm_up, stream=stream, unit="exams")
    return sorted((result_row(o) for o in outcomes), key=lambda r: (r["variant"], r["seed"]))


# ---------------------------------------------------------------------------------------------
# Outputs


def _f(x, digits: int = 1, scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x * scale:.{digits}f}"


def _stats(values: list[float]) -> tuple[float, float]:
    v = [x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return (float(np.mean(v)), float(np.min(v))) if v else (math.nan, math.nan)


def summary(rows: list[dict], wall_s: float, workers: str) -> dict:
    """The sweep's figures (also what ``summary.md`` shows)."""
    ok = [r for r in rows if not r["error"]]
    cov = [r["coverage_fraction"] for r in ok]
    sim_s = sum(r["exam_seconds"] for r in ok)
    reached = [r["time_to_95_s"] for r in ok if r["time_to_95_s"] is not None]
    return {
        "runs": len(rows),
        "failed": len(rows) - len(ok),
        "coverage_mean": _stats(cov)[0],
        "coverage_worst": _stats(cov)[1],
        "landmarks": {k: _stats([r[f"coverage_{k}"] for r in ok]) for k in LANDMARK_NAMES},
        "runs_coverage_ge_95": sum(c >= 0.95 for c in cov),
        "runs_every_landmark_ge_90": sum(
            all(r[f"coverage_{k}"] >= 0.90 for k in LANDMARK_NAMES) for r in ok
        ),
        "time_to_95_s_mean": float(np.mean(reached)) if reached else math.nan,
        "time_to_95_s_worst": float(np.max(reached)) if reached else math.nan,
        "runs_reaching_95": len(reached),
        "exam_seconds_mean": float(np.mean([r["exam_seconds"] for r in ok])) if ok else math.nan,
        "w_min": float(np.nanmin([r["w_min"] for r in ok])) if ok else math.nan,
        "runs_below_threshold": sum(r["w_below_threshold_s"] > 0 for r in ok),
        "w_below_threshold_s_total": float(sum(r["w_below_threshold_s"] for r in ok)),
        "gate_refusals": int(sum(r["gate_refusals"] for r in ok)),
        "runs_went_home": sum(r["homings"] > 0 for r in ok),
        "runs_left_lumen": sum(bool(r["left_lumen"]) for r in ok),
        "wall_contacts": int(sum(r["wall_contacts"] for r in ok)),
        "wall_seconds": float(sum(r["wall_seconds"] for r in ok)),
        "position_error_mm_mean": _stats([r["position_error_mm_mean"] for r in ok])[0],
        "sweep_wall_s": wall_s,
        "sim_exam_seconds": sim_s,
        "sweep_realtime_factor": sim_s / wall_s if wall_s > 0 else math.nan,
        "workers": workers,
    }


def summary_markdown(rows: list[dict], s: dict, variants: int, seeds: int) -> str:
    lines = [
        "# Coverage exam over stomach variants",
        "",
        f"{s['runs']} exams ({variants} variants × {seeds} seeds, {s['failed']} failed) on "
        f"{s['workers']}; wall {s['sweep_wall_s']:.0f} s for {s['sim_exam_seconds']:.0f} s of "
        f"simulated exams (real-time factor {s['sweep_realtime_factor']:.2f} for the whole sweep, "
        "set-up, planning and caches included).",
        "",
        "| figure | value |",
        "|---|---|",
        f"| coverage, mean | {_f(s['coverage_mean'], 2, 100)} % |",
        f"| coverage, worst | {_f(s['coverage_worst'], 2, 100)} % |",
        f"| runs with coverage ≥ 95 % | {s['runs_coverage_ge_95']} / {s['runs']} |",
        f"| runs with every landmark ≥ 90 % | {s['runs_every_landmark_ge_90']} / {s['runs']} |",
        f"| time to 95 %, mean / worst | {_f(s['time_to_95_s_mean'])} / "
        f"{_f(s['time_to_95_s_worst'])} s ({s['runs_reaching_95']} runs reach it) |",
        f"| exam length, mean | {_f(s['exam_seconds_mean'])} s |",
        f"| realized w, lowest | {_f(s['w_min'], 2)} |",
        f"| runs with realized w below the threshold | {s['runs_below_threshold']} "
        f"({_f(s['w_below_threshold_s_total'], 2)} s in all) |",
        f"| gate refusals of planned poses | {s['gate_refusals']} |",
        f"| runs that went home to plan again | {s['runs_went_home']} |",
        f"| runs that left the stomach | {s['runs_left_lumen']} |",
        f"| wall contacts / seconds in contact | {s['wall_contacts']} / "
        f"{_f(s['wall_seconds'], 2)} s |",
        f"| position error, mean | {_f(s['position_error_mm_mean'], 2)} mm |",
        "",
        "## Per landmark (mean / worst over the runs)",
        "",
        "| " + " | ".join(LANDMARK_NAMES) + " |",
        "|---" * len(LANDMARK_NAMES) + "|",
        "| "
        + " | ".join(
            f"{_f(s['landmarks'][k][0], 1, 100)} / {_f(s['landmarks'][k][1], 1, 100)} %"
            for k in LANDMARK_NAMES
        )
        + " |",
        "",
        "## Runs",
        "",
        "| variant | seed | coverage [%] | worst landmark [%] | t95 [s] | exam [s] | w min "
        "| contacts | error [mm] | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["error"]:
            lines.append(f"| {r['variant']} | {r['seed']} | failed: {r['error']} |||||||| |")
            continue
        worst = min(r[f"coverage_{k}"] for k in LANDMARK_NAMES)
        lines.append(
            f"| {r['variant']} | {r['seed']} | {_f(r['coverage_fraction'], 2, 100)} | "
            f"{_f(worst, 1, 100)} | {_f(r['time_to_95_s'])} | {_f(r['exam_seconds'])} | "
            f"{_f(r['w_min'], 2)} | {r['wall_contacts']} | "
            f"{_f(r['position_error_mm_mean'], 2)} | {_f(r['run_wall_s'], 0)} |"
        )
    return "\n".join(lines) + "\n"


def plot(path: Path, rows: list[dict]) -> None:
    """Total coverage per run (by variant) and each landmark's spread over the runs."""
    from sim.experiments.plots import _plt

    plt = _plt()
    ok = [r for r in rows if not r["error"]]
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2), dpi=110)
    a.scatter([r["variant"] for r in ok], [100 * r["coverage_fraction"] for r in ok], s=18)
    a.axhline(95, color="grey", ls="--", lw=0.8)
    a.axhline(90, color="grey", ls=":", lw=0.8)
    a.set_xlabel("stomach variant")
    a.set_ylabel("mucosa seen [%]")
    a.set_title("coverage per exam")
    a.grid(alpha=0.3)
    data = [[100 * r[f"coverage_{k}"] for r in ok] for k in LANDMARK_NAMES]
    b.boxplot(data, tick_labels=list(LANDMARK_NAMES))
    b.axhline(90, color="grey", ls="--", lw=0.8)
    b.set_ylabel("landmark seen [%]")
    b.set_title("per landmark over the exams (complete at ≥ 90 %)")
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_outputs(out: Path, rows: list[dict], s: dict, variants: int, seeds: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    cols = ["variant", "seed", *RESULT_COLUMNS, *TIMING_COLUMNS, "error", "worker"]
    with (out / "results.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    payload = {"summary": s, "results": rows}
    (out / "results.json").write_text(json.dumps(payload, indent=2, default=float) + "\n")
    (out / "summary.md").write_text(summary_markdown(rows, s, variants, seeds))
    plot(out / "coverage.png", rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sim.experiments exam-sweep", description=__doc__
    )
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--variants", type=int, default=20, help="stomach variants 0..N-1")
    parser.add_argument("--seeds", type=int, default=3, help="noise seeds per variant")
    parser.add_argument("--time-limit-s", type=float, default=ExamSpec.time_limit_s)
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    if not 1 <= args.variants <= 1000:
        parser.error(f"--variants must be in [1, 1000], got {args.variants}")
    if not 1 <= args.seeds <= 100:
        parser.error(f"--seeds must be in [1, 100], got {args.seeds}")
    if not 1.0 <= args.time_limit_s <= 3600.0:
        parser.error(f"--time-limit-s must be in [1, 3600], got {args.time_limit_s}")
    config = executor_config(args, parser)
    specs = specs_for(args.variants, args.seeds, time_limit_s=args.time_limit_s)
    start = time.perf_counter()
    try:
        rows = run_sweep(specs, config)
    except ExecutorError as exc:
        print(f"exam-sweep: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    where = config.address or f"{config.workers} {config.kind.value} worker(s) on this machine"
    s = summary(rows, wall, where)
    write_outputs(args.out, rows, s, args.variants, args.seeds)
    print((args.out / "summary.md").read_text())
    return 0 if s["failed"] == 0 else 1
