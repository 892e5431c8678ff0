"""``python -m sim.experiments arms --out DIR [--arm NAME ...] [--headings N] [--lumen-points N]``:
the arms of :mod:`sim.arm.registry` side by side.

Per arm:

- **RCM tracking**: the paper's RCM maneuver (the UR5's seed and field: seed 1, the dipole field,
  16 mm/s), its mean position error, or the gate's reason when it refuses the maneuver;
- **heading share at the hover**: of :data:`HEADINGS` headings spread evenly over the sphere
  (a Fibonacci lattice), the share where the predicted w stays at or above the default
  threshold: on the controller's way (its compiled prediction) from the home configuration to
  the one holding the capsule at the hover with that heading, and there;
- **lumen share**: of points spread through the stomach's lumen (a grid, at least
  :data:`LUMEN_CLEARANCE_M` from the wall), the same share at the default heading (down).

``DIR/metrics.json`` holds every figure and ``arms_heading_share_<arm>`` for each arm;
``DIR/summary.md`` the table. The redundancy objective for 7-joint arms (the issue's
``arms_heading_share_panda_redundant``) is not built yet: each 7-joint arm is measured with the
paper's step, which leaves the null space unused.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.registry import ArmName
from sim.errors import MagcapError
from sim.gate import GateLimits, predict_holding_configuration
from sim.params import Params, load_params

#: Headings tried at the hover (a Fibonacci lattice on the sphere).
HEADINGS = 200
#: Lumen points tried (about this many, on a grid through the lumen).
LUMEN_POINTS = 150
#: A lumen point is this far from the wall or more [m] (the distance grid holds ±15 mm).
LUMEN_CLEARANCE_M = 0.010
DOWN = np.array([0.0, 0.0, -1.0])
#: Thresholds the shares are also given at: at the default (2) every arm keeps nearly every
#: heading (where the step gives up heading, w stays above it), so the higher ones tell them apart.
THRESHOLDS = (2.0, 5.0, 10.0, 20.0)


def fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def lumen_points(n: int, clearance_m: float = LUMEN_CLEARANCE_M) -> np.ndarray:
    """About ``n`` points on a regular grid through the shipped stomach's lumen, each at least
    ``clearance_m`` inside its wall [m]."""
    from sim.anatomy.assets import default_stomach, default_stomach_sdf

    vertices = default_stomach().vertices_m
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    sdf = default_stomach_sdf()
    # The grid's spacing from the lumen's volume: refine until about n points are inside.
    spacing = float(np.cbrt(np.prod(hi - lo) / (4 * n)))
    for _ in range(8):
        axes = [np.arange(a + spacing / 2, b, spacing) for a, b in zip(lo, hi, strict=True)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        inside = grid[sdf.distance_m(grid) <= -clearance_m]
        if len(inside) >= n:
            return inside
        spacing *= 0.8
    return inside


def share_above(
    arm: ArmMagnet, params: Params, q_home: np.ndarray, poses: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[float, list[float]]:
    """The share of ``poses`` (position [m], unit heading) where the predicted w stays at or
    above the default threshold, on the controller's way from the home configuration to the
    pose's holding configuration and there; and each pose's lowest w."""
    threshold = GateLimits().w_threshold
    ws = []
    for position, heading in poses:
        way = predict_holding_configuration(arm, params, q_home, position, heading)
        ws.append(min(way.w, way.w_min_along))
    return float(np.mean([w >= threshold for w in ws])), ws


def _shares(what: str, share: float, ws: list[float]) -> dict:
    return {
        f"{what}_share": share,
        f"{what}_w_min": float(np.min(ws)),
        f"{what}_w_median": float(np.median(ws)),
        f"{what}_share_at": {f"{t:g}": float(np.mean(np.array(ws) >= t)) for t in THRESHOLDS},
    }


def rcm_error_mm(name: ArmName) -> dict:
    """The RCM maneuver's mean position error [mm] on the arm, or why the gate refused it."""
    from sim.experiments.log import run_metrics
    from sim.experiments.runner import RunSettings, run_maneuver, simulation_for
    from sim.plant.fields import FieldModel
    from sim.scenario.presets import make_maneuver

    settings = RunSettings(seed=1, field_model=FieldModel.DIPOLE, settle_s=8.0, arm=name.value)
    sim = simulation_for(settings)
    maneuver = make_maneuver("rcm", sim.arm, sim.params, speed_m_s=0.016)
    decision = sim.check_preset(maneuver)
    if not decision.accepted:
        return {"rcm_error_mm_mean": None, "rcm_refused": decision.reason}
    log, wall = run_maneuver(sim, maneuver, settings)
    return {"rcm_error_mm_mean": run_metrics(log, wall)["position_error_mm_mean"]}


def measure_arm(
    name: ArmName, headings: int, lumen: np.ndarray | None, *, rcm: bool = True
) -> dict:
    """Every figure of one arm; ``lumen``: the lumen points (None: no lumen figures), ``rcm``:
    with the RCM maneuver (a closed-loop run)."""
    start = time.perf_counter()
    params = load_params(arm=name.value)
    arm = ArmMagnet(params)
    from sim.scenario.presets import hover_configuration

    q_home = hover_configuration(arm, params)
    hover = np.asarray(params.scene.tank_center_m, dtype=float)
    heading_share, heading_w = share_above(
        arm, params, q_home, [(hover, h) for h in fibonacci_sphere(headings)]
    )
    out = {
        "arm": name.value,
        "joints": arm.n_joints,
        "headings": headings,
        **_shares("heading", heading_share, heading_w),
    }
    if lumen is not None:
        lumen_share, lumen_w = share_above(arm, params, q_home, [(p, DOWN) for p in lumen])
        out.update(lumen_points=len(lumen), **_shares("lumen", lumen_share, lumen_w))
    if rcm:
        out.update(rcm_error_mm(name))
    out["wall_s"] = time.perf_counter() - start
    return out


def summary_markdown(rows: list[dict]) -> str:
    """The comparison's table."""
    threshold = GateLimits().w_threshold
    lines = [
        "# The arms side by side",
        "",
        f"Shares of poses whose predicted holding w is at or above the default threshold "
        f"({threshold:g}): headings over the sphere at the hover, and lumen points at the "
        "default heading (down). RCM: the paper's maneuver, mean position error.",
        "",
        "| arm | joints | heading share | lumen share | heading share at w ≥ "
        + ", ".join(f"{t:g}" for t in THRESHOLDS)
        + " | lowest w (headings, lumen) | RCM error (mm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['arm']} | — | — | — | — | — | {r['error']} |")
            continue
        rcm = r["rcm_error_mm_mean"]
        rcm_text = f"{rcm:.2f}" if rcm is not None else f"refused: {r['rcm_refused']}"
        at = " / ".join(f"{100 * v:.0f} %" for v in r["heading_share_at"].values())
        lines.append(
            f"| {r['arm']} | {r['joints']} | {100 * r['heading_share']:.1f} % | "
            f"{100 * r['lumen_share']:.1f} % | {at} | "
            f"{r['heading_w_min']:.1f}, {r['lumen_w_min']:.1f} | {rcm_text} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.experiments arms", description=__doc__)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument(
        "--arm", action="append", choices=[a.value for a in ArmName], help="(every arm)"
    )
    parser.add_argument("--headings", type=int, default=HEADINGS)
    parser.add_argument("--lumen-points", type=int, default=LUMEN_POINTS)
    args = parser.parse_args(argv)
    if not 10 <= args.headings <= 10_000:
        parser.error(f"--headings must be in [10, 10000], got {args.headings}")
    if not 10 <= args.lumen_points <= 10_000:
        parser.error(f"--lumen-points must be in [10, 10000], got {args.lumen_points}")
    lumen = lumen_points(args.lumen_points)
    rows, metrics = [], {}
    for value in args.arm or [a.value for a in ArmName]:
        name = ArmName(value)
        try:
            row = measure_arm(name, args.headings, lumen)
        except MagcapError as error:  # an arm that cannot be set up: said, the others go on
            row = {"arm": name.value, "error": str(error)}
        rows.append(row)
        metrics[name.value] = row
        if "heading_share" in row:
            metrics[f"arms_heading_share_{name.value}"] = row["heading_share"]
        print(json.dumps(row))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    (args.out / "summary.md").write_text(summary_markdown(rows))
    return 0


__all__ = ["fibonacci_sphere", "lumen_points", "main", "measure_arm", "share_above"]
