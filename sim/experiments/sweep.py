"""``python -m sim.experiments sweep --out DIR``: the robustness study over a grid of settings.

The grid: localization rate {30, 60, 90 Hz} × noise σ {0.25, 0.5, 1 mm} × truth field {dipole,
cylinder, distorted} × control rate {25, 50 Hz} × seeds, on the RCM (Fig. 12) and raster
(Fig. 10, 4 mm/s) maneuvers; every run independent (:func:`sim.experiments.runner.run_maneuver`
from a fresh simulation). Outputs: ``results.csv``, ``results.json``, ``summary.md`` (mean
errors per factor level and per grid cell) and ``factors.png`` (mean error against each
factor, one line per maneuver).

Executors (:mod:`sim.experiments.executor`): ``local`` (default) runs on ``--workers`` processes
of this machine; ``--executor dask`` runs the same sweep on Dask distributed, on the scheduler
at ``--address tcp://host:8786`` or, without one, on a local cluster of ``--workers`` processes
(127.0.0.1 only). Each worker compiles or loads the numba kernels once
(:func:`sim.warmup.warm_up`) before its first run. The per-run metrics do not depend on the
executor (seeded runs, one thread per worker); ``wall_seconds`` and ``realtime_factor`` do.

The full grid is 3·3·3·2·seeds·2 runs; the cylinder field makes the plant ~7× slower. ``--quick``
runs a tiny grid with short maneuvers; ``--rates``, ``--noise-mm``, ``--fields``,
``--control-hz``, ``--maneuvers`` restrict the factors. Slow runs are submitted first so both
cores stay busy to the end; progress (runs done, time left) goes to stderr.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from sim.experiments.executor import (
    ExecutorConfig,
    ExecutorError,
    add_executor_arguments,
    executor_config,
    run_all,
)
from sim.plant.fields import FieldModel

FACTORS = ("localization_hz", "noise_mm", "field", "control_hz")
FULL = {
    "localization_hz": (30.0, 60.0, 90.0),
    "noise_mm": (0.25, 0.5, 1.0),
    "field": ("dipole", "cylinder", "distorted"),
    "control_hz": (25.0, 50.0),
    "maneuver": ("rcm", "raster"),
}
QUICK = {
    "localization_hz": (30.0, 90.0),
    "noise_mm": (0.5,),
    "field": ("dipole",),
    "control_hz": (25.0,),
    "maneuver": ("rcm", "raster"),
}
MANEUVERS = ("rcm", "raster")
#: Maneuver arguments: the paper's (RCM at 2 mm/s, the 4 mm/s raster) and a short version.
MANEUVER_KWARGS = {
    "rcm": {"full": {}, "short": {"speed_m_s": 0.008}},
    "raster": {"full": {"speed_m_s": 0.004}, "short": {"speed_m_s": 0.008, "periods": 1}},
}
# Relative cost of a run, for the submission order and the time-left estimate.
_FIELD_COST = {"dipole": 1.0, "distorted": 1.3, "cylinder": 7.0}

METRIC_COLUMNS = (
    "position_error_mm_mean",
    "position_error_mm_std",
    "position_error_mm_max",
    "heading_error_deg_mean",
    "heading_error_deg_max",
    "w_min",
    "heading_sacrificed_fraction",
    "sim_seconds",
    "wall_seconds",
    "realtime_factor",
)


@dataclass(frozen=True)
class RunSpec:
    """One run of the sweep (rates [Hz], noise σ per axis [mm], settle time [s])."""

    maneuver: str
    localization_hz: float
    noise_mm: float
    field: str
    control_hz: float
    seed: int
    settle_s: float
    short: bool

    @property
    def cost(self) -> float:
        return _FIELD_COST.get(self.field, 1.0) * (0.3 if self.short else 1.0)


def run_one(spec: RunSpec) -> dict[str, float]:
    """Run one spec in a fresh simulation; its metrics (:data:`METRIC_COLUMNS`). May raise."""
    from sim.experiments.log import run_metrics
    from sim.experiments.runner import RunSettings, run_maneuver, simulation_for
    from sim.scenario.presets import make_maneuver

    settings = RunSettings(
        localization_hz=spec.localization_hz,
        noise_std_m=spec.noise_mm / 1e3,
        field_model=FieldModel(spec.field),
        seed=spec.seed,
        control_rate_hz=spec.control_hz,
        settle_s=spec.settle_s,
    )
    sim = simulation_for(settings)
    kwargs = MANEUVER_KWARGS[spec.maneuver]["short" if spec.short else "full"]
    maneuver = make_maneuver(spec.maneuver, sim.arm, sim.params, **kwargs)
    log, wall = run_maneuver(sim, maneuver, settings)
    metrics = run_metrics(log, wall)
    return {k: metrics[k] for k in METRIC_COLUMNS}


def grid_specs(levels: dict[str, tuple], seeds: int, settle_s: float, short: bool) -> list[RunSpec]:
    """Every combination of the factor levels and seeds, slowest first."""
    specs = [
        RunSpec(man, float(loc), float(noise), field, float(ctrl), seed, settle_s, short)
        for man, loc, noise, field, ctrl, seed in itertools.product(
            levels["maneuver"],
            levels["localization_hz"],
            levels["noise_mm"],
            levels["field"],
            levels["control_hz"],
            range(seeds),
        )
    ]
    return sorted(specs, key=lambda s: -s.cost)  # longest first: no straggler at the end


def run_sweep(
    specs: list[RunSpec], config: ExecutorConfig | None = None, *, stream: TextIO | None = None
) -> list[dict]:
    """Run every spec on the executor of ``config``, progress on ``stream``; rows in grid order.

    Raises :class:`~sim.experiments.executor.ExecutorError` if the executor cannot run.
    """
    from sim.warmup import warm_up

    outcomes = run_all(
        run_one, specs, config, cost=lambda s: s.cost, worker_setup=warm_up, stream=stream
    )
    key = ("maneuver", "field", "localization_hz", "noise_mm", "control_hz", "seed")
    rows = [o.row(METRIC_COLUMNS) for o in outcomes]  # a failed run: NaN metrics and its error
    return sorted(rows, key=lambda r: tuple(r[k] for k in key))


# ---------------------------------------------------------------------------------------------
# Outputs


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if not r["error"]]


def factor_table(rows: list[dict], factor: str, metric: str = "position_error_mm_mean"):
    """{maneuver: {level: (mean, std, n)}} of ``metric`` over the runs at each level."""
    out: dict[str, dict] = {}
    for r in _ok(rows):
        out.setdefault(r["maneuver"], {}).setdefault(r[factor], []).append(r[metric])
    return {
        man: {lev: (float(np.mean(v)), float(np.std(v)), len(v)) for lev, v in sorted(d.items())}
        for man, d in out.items()
    }


def write_csv(path: Path, rows: list[dict]) -> None:
    cols = [*RunSpec.__dataclass_fields__, *METRIC_COLUMNS, "error", "worker"]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _level(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _f(x: float, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def summary_markdown(rows: list[dict], levels: dict, seeds: int, wall_s: float) -> str:
    """The summary: mean error per factor level (per maneuver), then per grid cell."""
    failed = [r for r in rows if r["error"]]
    short = rows[0]["short"] if rows else False
    lines = [
        "# Robustness sweep",
        "",
        f"{len(rows)} runs ({len(failed)} failed), {seeds} seed(s) each, "
        f"{'short' if short else 'full-length'} maneuvers, wall {wall_s:.0f} s. Errors: true "
        "capsule position against the reference, mean over each run; below, mean ± std over "
        "the runs at each level (all other factors pooled).",
        "",
        "Levels: " + "; ".join(f"{k} {list(v)}" for k, v in levels.items()) + ".",
        "",
        "The paper (Fig. 12, RCM, 90/60/30 Hz): 2.1 / 2.2 / 2.8 mm mean error.",
    ]
    for factor in FACTORS:
        table = factor_table(rows, factor)
        lines += ["", f"## Mean position error against {factor}", ""]
        lines += ["| maneuver | " + " | ".join(_level(lv) for lv in levels[factor]) + " |"]
        lines += ["|---" * (1 + len(levels[factor])) + "|"]
        for man, by_level in table.items():
            cells = [
                f"{_f(by_level[lv][0])} ± {_f(by_level[lv][1])}" if lv in by_level else "—"
                for lv in levels[factor]
            ]
            lines.append(f"| {man} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Every cell (seeds pooled)",
        "",
        "| maneuver | field | localization [Hz] | noise σ [mm] | control [Hz] | mean error [mm] "
        "| max error [mm] | heading mean [°] | w min | runs |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    cells: dict[tuple, list[dict]] = {}
    for r in _ok(rows):
        key = (r["maneuver"], r["field"], r["localization_hz"], r["noise_mm"], r["control_hz"])
        cells.setdefault(key, []).append(r)
    for key, group in sorted(cells.items()):
        mean = [g["position_error_mm_mean"] for g in group]
        lines.append(
            f"| {key[0]} | {key[1]} | {key[2]:g} | {key[3]:g} | {key[4]:g} | "
            f"{_f(float(np.mean(mean)))} ± {_f(float(np.std(mean)))} | "
            f"{_f(max(g['position_error_mm_max'] for g in group))} | "
            f"{_f(float(np.mean([g['heading_error_deg_mean'] for g in group])), 1)} | "
            f"{_f(min(g['w_min'] for g in group))} | {len(group)} |"
        )
    if failed:
        lines += ["", "## Failed runs", ""]
        lines += [
            f"- {r['maneuver']} {r['field']} {r['localization_hz']:g} Hz σ {r['noise_mm']:g} mm "
            f"control {r['control_hz']:g} Hz seed {r['seed']}: {r['error']}"
            for r in failed
        ]
    return "\n".join(lines) + "\n"


def plot_factors(path: Path, rows: list[dict], levels: dict) -> None:
    """One panel per factor: mean error (± std over runs) at each level, one line a maneuver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(FACTORS), figsize=(4.0 * len(FACTORS), 3.6), dpi=110)
    for ax, factor in zip(axes, FACTORS, strict=True):
        xs = list(levels[factor])
        for man, by_level in factor_table(rows, factor).items():
            idx = [i for i, lv in enumerate(xs) if lv in by_level]
            mean = [by_level[xs[i]][0] for i in idx]
            std = [by_level[xs[i]][1] for i in idx]
            ax.errorbar(idx, mean, yerr=std, marker="o", capsize=3, label=man)
        ax.set_xticks(range(len(xs)), [_level(x) for x in xs])
        ax.set_xlabel(factor.replace("_", " "))
        ax.set_ylabel("mean position error [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Robustness sweep: mean error against each factor (others pooled)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_outputs(out: Path, rows: list[dict], levels: dict, seeds: int, wall_s: float) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", rows)
    payload = {
        "levels": {k: list(v) for k, v in levels.items()},
        "seeds": seeds,
        "runs": len(rows),
        "failed": sum(1 for r in rows if r["error"]),
        "wall_seconds": wall_s,
        "by_factor": {
            f: {m: {str(k): v for k, v in t.items()} for m, t in factor_table(rows, f).items()}
            for f in FACTORS
        },
        "results": rows,
    }
    (out / "results.json").write_text(json.dumps(payload, indent=2, default=float) + "\n")
    (out / "summary.md").write_text(summary_markdown(rows, levels, seeds, wall_s))
    plot_factors(out / "factors.png", rows, levels)


# ---------------------------------------------------------------------------------------------
# Command line


def _list(kind, allowed=None):
    def parse(text: str):
        try:
            values = tuple(kind(x) for x in text.split(",") if x.strip())
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"not a comma-separated list: {text!r}") from exc
        if not values:
            raise argparse.ArgumentTypeError("empty list")
        bad = [v for v in values if allowed is not None and v not in allowed]
        if bad:
            raise argparse.ArgumentTypeError(f"{bad} not in {sorted(allowed)}")
        return values

    return parse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sim.experiments sweep",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--seeds", type=int, default=3, help="seeds per grid cell (default 3)")
    p.add_argument("--quick", action="store_true", help="tiny grid, short maneuvers, 1 seed")
    p.add_argument("--short", action="store_true", help="shortened maneuvers (~15 s)")
    p.add_argument("--rates", type=_list(float), help="localization rates [Hz], e.g. 30,90")
    p.add_argument("--noise-mm", type=_list(float), help="noise σ [mm], e.g. 0.25,1")
    fields = {m.value for m in FieldModel}
    p.add_argument("--fields", type=_list(str, fields), help="e.g. dipole,distorted")
    p.add_argument("--control-hz", type=_list(float), help="control rates [Hz], e.g. 25,50")
    p.add_argument("--maneuvers", type=_list(str, set(MANEUVERS)), help="rcm,raster")
    p.add_argument("--settle-s", type=float, default=None, help="settling time (20 s; quick 8)")
    add_executor_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not 1 <= args.seeds <= 1000:
        parser.error(f"--seeds must be in [1, 1000], got {args.seeds}")
    config = executor_config(args, parser)
    levels = dict(QUICK if args.quick else FULL)
    seeds = 1 if args.quick and args.seeds == 3 else args.seeds
    for name, value in (
        ("localization_hz", args.rates),
        ("noise_mm", args.noise_mm),
        ("field", args.fields),
        ("control_hz", args.control_hz),
        ("maneuver", args.maneuvers),
    ):
        if value is not None:
            levels[name] = value
    for hz in levels["localization_hz"]:
        if not 1.0 <= hz <= 1000.0:
            parser.error(f"--rates must be in [1, 1000] Hz, got {hz}")
    for hz in levels["control_hz"]:
        if not 1.0 <= hz <= 200.0:
            parser.error(f"--control-hz must be in [1, 200] Hz, got {hz}")
    for mm in levels["noise_mm"]:
        if not 0.0 <= mm <= 50.0:
            parser.error(f"--noise-mm must be in [0, 50] mm, got {mm}")
    settle = args.settle_s if args.settle_s is not None else (8.0 if args.quick else 20.0)
    if settle < 0:
        parser.error(f"--settle-s must be ≥ 0, got {settle}")
    specs = grid_specs(levels, seeds, settle, short=args.quick or args.short)
    start = time.perf_counter()
    try:
        rows = run_sweep(specs, config)
    except ExecutorError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    wall = time.perf_counter() - start
    write_outputs(args.out, rows, levels, seeds, wall)
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
