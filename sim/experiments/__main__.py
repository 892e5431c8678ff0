"""``python -m sim.experiments NAME --out DIR [--localization-hz HZ] [--field MODEL] [--seed N]``.

NAME is one of the paper's experiments (raster, heading, ushape, rcm, singular-levitate,
singular-transition, singular-ushape) or ``all``. Each writes ``metrics.json`` and PNG plots
(paths in the x–z and y–z planes, errors, w, and joint speeds for the singular cases); ``all``
writes one folder per experiment, RCM at 30/60/90 Hz, and ``summary.md``.

``--arm NAME`` (ur3, ur5, ur10, panda, xarm7, kinova) or ``--arm-urdf FILE --arm-tip FRAME``
runs them with another arm (:mod:`sim.arm.registry`).

``python -m sim.experiments visualization --out DIR`` measures the coverage lost when heading is
given up, inside the stomach (:mod:`sim.experiments.visualization`).

``--mcap`` also writes each run as an MCAP file with Foxglove's schemas (DIR/runs/VARIANT.mcap:
the joints, the frames, w and the errors; :mod:`sim.experiments.mcap_log`).

``--heading-sensing`` gives the localizer a heading channel (σ ``--heading-noise-deg`` per axis)
and closes the heading loop on the filtered estimate. A single experiment then runs closed loop;
``all`` runs both, the paper's open loop in DIR/NAME and the closed loop in DIR/closed-loop/NAME,
and ``summary.md`` puts them side by side.

``python -m sim.experiments sweep --out DIR ...`` runs the robustness study over a grid of
settings (see :mod:`sim.experiments.sweep`, ``sweep --help``).

``python -m sim.experiments exam --out DIR [--seed N] [--stomach VARIANT]`` runs the autonomous
coverage exam in the stomach (:mod:`sim.experiments.exam`); ``exam-sweep --out DIR --variants N
--seeds K [--executor local|dask] [--address ...]`` runs it over variants and seeds
(:mod:`sim.experiments.exam_sweep`).

``python -m sim.experiments drills --seeds N --out DIR`` runs the expert's reference on each
training drill (:mod:`sim.experiments.drills`).

``python -m sim.experiments arms --out DIR`` compares the arms of the registry: RCM tracking,
the share of headings and of the lumen with w at or above the threshold
(:mod:`sim.experiments.arms`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from sim.arm.model import ArmMagnet
from sim.arm.options import add_arm_arguments, check_arm_arguments
from sim.errors import MagcapError
from sim.experiments.runner import RunSettings
from sim.experiments.suite import EXPERIMENTS, rcm_rates, run_experiment
from sim.experiments.summary import CLOSED_LOOP_DIR, summary_markdown
from sim.plant.fields import FieldModel


def _write(out: Path, metrics: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")


def _one(args: tuple[str, Path, RunSettings]) -> tuple[str, dict]:
    name, out, settings = args
    metrics = run_experiment(name, out, settings)
    _write(out, metrics)
    return name, metrics


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "sweep":  # its own options: see sim/experiments/sweep.py
        from sim.experiments.sweep import main as sweep_main

        return sweep_main(argv[1:])
    if argv and argv[0] == "exam-sweep":
        from sim.experiments.exam_sweep import main as exam_sweep_main

        return exam_sweep_main(argv[1:])
    if argv and argv[0] == "exam":
        return _exam(argv[1:])
    if argv and argv[0] == "arms":  # the arms side by side: sim/experiments/arms.py
        from sim.experiments.arms import main as arms_main

        return arms_main(argv[1:])
    if argv and argv[0] == "drills":  # the drills' expert reference: sim/experiments/drills.py
        from sim.experiments.drills import main as drills_main

        return drills_main(argv[1:])
    if (
        argv and argv[0] == "visualization"
    ):  # the camera's experiment: sim/experiments/visualization.py
        from sim.experiments.visualization import main as visualization_main

        return visualization_main(argv[1:])
    parser = argparse.ArgumentParser(prog="python -m sim.experiments", description=__doc__)
    parser.add_argument(
        "name",
        choices=[
            *EXPERIMENTS,
            "all",
            "sweep",
            "exam",
            "exam-sweep",
            "visualization",
            "drills",
            "arms",
        ],
    )
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--localization-hz", type=float, default=90.0)
    parser.add_argument("--noise-mm", type=float, default=0.5, help="localization σ per axis")
    parser.add_argument("--field", choices=[m.value for m in FieldModel], default="distorted")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--control-hz", type=float, default=25.0)
    parser.add_argument("--settle-s", type=float, default=20.0, help="lift-off and settling time")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes for 'all'")
    add_arm_arguments(parser)
    parser.add_argument(
        "--heading-sensing",
        action="store_true",
        help="5-DOF localizer: closed-loop heading ('all' runs open and closed loop side by side)",
    )
    parser.add_argument(
        "--heading-noise-deg", type=float, default=1.0, help="heading σ per axis [°] (1)"
    )
    parser.add_argument(
        "--mcap",
        action="store_true",
        help="also write each run as MCAP with Foxglove's schemas (DIR/runs/<variant>.mcap)",
    )
    args = parser.parse_args(argv)
    check_arm_arguments(parser, args)
    if not 1.0 <= args.localization_hz <= 1000.0:
        parser.error(f"--localization-hz must be in [1, 1000], got {args.localization_hz}")
    if not 0.0 <= args.noise_mm <= 50.0:
        parser.error(f"--noise-mm must be in [0, 50], got {args.noise_mm}")
    if not 1.0 <= args.control_hz <= 200.0:
        parser.error(f"--control-hz must be in [1, 200], got {args.control_hz}")
    if args.settle_s < 0:
        parser.error(f"--settle-s must be ≥ 0, got {args.settle_s}")
    if not 0.0 <= args.heading_noise_deg <= 30.0:
        parser.error(f"--heading-noise-deg must be in [0, 30], got {args.heading_noise_deg}")
    settings = RunSettings(
        localization_hz=args.localization_hz,
        noise_std_m=args.noise_mm / 1e3,
        field_model=FieldModel(args.field),
        seed=args.seed,
        control_rate_hz=args.control_hz,
        settle_s=args.settle_s,
        heading_sensing=args.heading_sensing,
        heading_noise_std_rad=math.radians(args.heading_noise_deg),
        mcap=args.mcap,
        arm=args.arm,
        arm_urdf=args.arm_urdf,
        arm_tip=args.arm_tip,
    )
    try:  # a bad arm is said once, in a line, before any run starts
        ArmMagnet(settings.params())
    except MagcapError as error:
        parser.error(str(error))
    start = time.perf_counter()
    if args.name != "all":
        _, metrics = _one((args.name, args.out, settings))
        print(json.dumps({k: v for k, v in metrics.items() if k != "runs"}, indent=2))
        return 0
    # Open loop (the paper) always, in DIR/NAME; with --heading-sensing also the closed loop, in
    # DIR/closed-loop/NAME, with the same seed (the position noise streams are the same).
    modes = {"open": (args.out, replace(settings, heading_sensing=False))}
    if settings.heading_sensing:
        modes["closed"] = (args.out / CLOSED_LOOP_DIR, settings)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rcm_futures = {mode: pool.submit(rcm_rates, out, st) for mode, (out, st) in modes.items()}
        jobs = {
            mode: [(name, out / name, st) for name in EXPERIMENTS if name != "rcm"]
            for mode, (out, st) in modes.items()
        }
        # Executor.map submits every job at once: both modes share the pool's workers.
        pending = {mode: pool.map(_one, runs) for mode, runs in jobs.items()}
        others = {mode: dict(done) for mode, done in pending.items()}
        rcm = {mode: future.result() for mode, future in rcm_futures.items()}
    results = {}
    for mode, (out, _) in modes.items():
        for hz, m in rcm[mode].items():
            _write(out / f"rcm-{hz:g}hz", m)
        results[mode] = {"rcm": rcm[mode][90.0], **others[mode]}
    (args.out / "summary.md").write_text(
        summary_markdown(results["open"], rcm["open"], settings, closed=results.get("closed"))
    )
    print((args.out / "summary.md").read_text())
    print(f"wall {time.perf_counter() - start:.1f} s")
    return 0


def _exam(argv: list[str]) -> int:
    from sim.experiments.exam import ExamSpec, run_exam

    parser = argparse.ArgumentParser(prog="python -m sim.experiments exam")
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stomach", type=int, default=0, help="variant (0 = the shipped one)")
    parser.add_argument("--localization-hz", type=float, default=90.0)
    parser.add_argument("--noise-mm", type=float, default=0.5, help="localization σ per axis")
    parser.add_argument("--field", choices=[m.value for m in FieldModel], default="distorted")
    parser.add_argument("--time-limit-s", type=float, default=ExamSpec.time_limit_s)
    args = parser.parse_args(argv)
    if args.stomach < 0:
        parser.error(f"--stomach must be ≥ 0, got {args.stomach}")
    if not 1.0 <= args.localization_hz <= 1000.0:
        parser.error(f"--localization-hz must be in [1, 1000], got {args.localization_hz}")
    if not 0.0 <= args.noise_mm <= 50.0:
        parser.error(f"--noise-mm must be in [0, 50], got {args.noise_mm}")
    if not 1.0 <= args.time_limit_s <= 3600.0:
        parser.error(f"--time-limit-s must be in [1, 3600], got {args.time_limit_s}")
    spec = ExamSpec(
        variant=args.stomach, seed=args.seed, noise_mm=args.noise_mm,
        localization_hz=args.localization_hz, field=args.field, time_limit_s=args.time_limit_s,
    )  # fmt: skip
    metrics = run_exam(spec, args.out)
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
