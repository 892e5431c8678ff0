"""``python -m sim.analysis NAME --out DIR``: write a figure (PNG) and ``DIR/metrics.json``.

Reports:
    sigma5     Fig. 2: σ5 of J̃_F on a plane containing m_a.
    jfa-map    Figs. 3–4: largest singular value of J̃_FA⁺ on the y–z and x–z planes through
               the capsule for a wanted heading (``--heading``, ``--plane``), with the poses of
               the fifteen numbered 0.3 mN forces.
    scaling    Figs. 6–7: equilibrium distance and force slope against ‖m_a‖‖m_c‖ and the
               apparent weight; the force poses with ‖m_a‖‖m_c‖ scaled ×2, ×4, ×8.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from sim.arm.options import add_arm_arguments, check_arm_arguments
from sim.errors import ArmModelError, InvalidInputError

#: Grid points per axis when ``--points`` is not given.
DEFAULT_POINTS = {"sigma5": 301, "jfa-map": 121, "scaling": 101}


def _sigma5(out: Path, args: argparse.Namespace) -> dict:
    from sim.analysis.sigma5 import plot_sigma5, sigma5_map

    result = sigma5_map(n=args.points)
    plot_sigma5(result, str(out / "sigma5.png"))
    return result.metrics()


def _planes(args: argparse.Namespace) -> tuple[str, ...]:
    return ("yz", "xz") if args.plane == "both" else (args.plane,)


def _jfa_map(out: Path, args: argparse.Namespace) -> dict:
    from sim.analysis.jfa_map import jfa_report
    from sim.analysis.jfa_plot import plot_jfa
    from sim.arm.model import ArmMagnet
    from sim.arm.options import params_from_args

    params = params_from_args(args)
    arm = ArmMagnet(params)
    report = jfa_report(arm, params, args.heading, _planes(args), args.points, workers=args.workers)
    m = report.metrics
    title = (
        f"Largest singular value of J̃_FA⁺ (eq. 18), {args.points}×{args.points} points; "
        f"pose 0 at {m['levitation_distance_m'] * 1e3:.1f} mm; "
        f"unreachable forces {m['unreachable_forces'] or 'none'}"
    )
    plot_jfa(report.slices, report.poses, str(out / "jfa_map.png"), title)
    return m


def _scaling(out: Path, args: argparse.Namespace) -> dict:
    from sim.analysis.scaling import scaling_report

    return scaling_report(out, args.points, workers=args.workers, planes=_planes(args))


REPORTS = {"sigma5": _sigma5, "jfa-map": _jfa_map, "scaling": _scaling}


def _heading(text: str):
    from sim.analysis.jfa_map import parse_heading

    try:
        return parse_heading(text)
    except InvalidInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def _brief(value):
    """The metrics without the per-pose lists (they stay in metrics.json)."""
    if isinstance(value, dict):
        return {k: _brief(v) for k, v in value.items() if k not in ("poses", "force_poses")}
    return value


def _join_negative_heading(argv: list[str]) -> list[str]:
    """``--heading -x`` → ``--heading=-x``: argparse would read ``-x`` as an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] == "--heading" and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"--heading={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sim.analysis",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", choices=sorted(REPORTS), help="which report")
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument(
        "--points", type=int, default=None, help=f"grid points per axis (default {DEFAULT_POINTS})"
    )
    parser.add_argument(
        "--heading",
        type=_heading,
        default="-z",
        help="jfa-map: wanted capsule heading, -z, +x, y or x,y,z (default -z)",
    )
    parser.add_argument("--plane", choices=["yz", "xz", "both"], default="both")
    parser.add_argument("--workers", type=int, default=2, help="processes for the maps")
    add_arm_arguments(parser)
    args = parser.parse_args(_join_negative_heading(sys.argv[1:] if argv is None else argv))
    check_arm_arguments(parser, args)
    if args.points is None:
        args.points = DEFAULT_POINTS[args.name]
    if args.points < 10:
        parser.error(f"--points must be at least 10, got {args.points}")
    if args.points > 1001:
        parser.error(f"--points must be at most 1001, got {args.points}")
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    try:
        metrics = REPORTS[args.name](args.out, args)
    except ArmModelError as error:  # a bad --arm-urdf or --arm-tip: one line, not a traceback
        parser.error(str(error))
    metrics["wall_seconds"] = time.perf_counter() - start
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps(_brief(metrics), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
