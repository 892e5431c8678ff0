"""Scaling the actuator magnet (the paper's sec. 2.3, Figs. 6 and 7).

Fig. 6: the equilibrium distance ‖p‖_equal (eq. 35) and the force slope d‖f‖/d‖p‖ there
(eq. 36) against the product ‖m_a‖‖m_c‖ [A²·m⁴] and the apparent weight ‖f_w‖ [N], log–log
contour plots with the paper's set-up marked (3.30 A²·m⁴, 0.5 mN: 0.251 m and −8 mN/m).

Fig. 7: the fifteen force poses when ‖m_a‖‖m_c‖ is scaled by 2, 4 and 8, overlaid on the jfa
map of Fig. 3 (ĥ = −z). J̃_FA does not depend on ‖m_a‖‖m_c‖ (the force rows are divided by
‖f_m‖), so one map serves every scale; at a fixed direction p̂ the force falls as ‖p‖⁻⁴, so
each pose moves outward along p̂ by s^(1/4). The poses are solved afresh at each scale (not
just multiplied) and the metrics report how well they follow s^(1/4).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sim.analysis.force_poses import ForcePose, solve_force_poses
from sim.magnetics.dipole import equilibrium_distance, force_slope

SCALES = (2.0, 4.0, 8.0)
#: The paper's figures for its set-up (sec. 2.3).
PAPER = {"equilibrium_distance_m": 0.251, "force_slope_n_per_m": -8e-3, "product_a2m4": 3.30}

# Fig. 6's axes: ‖m_a‖‖m_c‖ [A²·m⁴] and ‖f_w‖ [N], both logarithmic.
_PRODUCT_RANGE = (0.1, 100.0)
_WEIGHT_RANGE = (5e-5, 5e-2)
_MM_LEVELS = [40, 60, 80, 100, 150, 200, 250, 300, 400, 600]
_SLOPE_LEVELS = [0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000]


def fig6_grids(n: int = 121) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(product [A²·m⁴], weight [N], distance [m], slope [N/m]) on an n×n log grid.

    Eqs. (35)–(36) depend on the moments only through their product: m_a = product, m_c = 1.
    """
    product = np.geomspace(*_PRODUCT_RANGE, n)
    weight = np.geomspace(*_WEIGHT_RANGE, n)
    dist = np.array([[equilibrium_distance(pr, 1.0, w) for pr in product] for w in weight])
    slope = np.array([[force_slope(pr, 1.0, w) for pr in product] for w in weight])
    return product, weight, dist, slope


def log_log_exponents(product, weight, dist, slope) -> dict[str, float]:
    """Least-squares exponents of distance and |slope| in product and weight (eqs. 35–36:
    1/4 and −1/4; −1/4 and 5/4), from the sampled grids."""
    lp, lw = np.meshgrid(np.log(product), np.log(weight))
    a = np.column_stack([lp.ravel(), lw.ravel(), np.ones(lp.size)])
    cd = np.linalg.lstsq(a, np.log(dist).ravel(), rcond=None)[0]
    cs = np.linalg.lstsq(a, np.log(-slope).ravel(), rcond=None)[0]
    return {
        "distance_vs_product": float(cd[0]),
        "distance_vs_weight": float(cd[1]),
        "slope_vs_product": float(cs[0]),
        "slope_vs_weight": float(cs[1]),
    }


def plot_fig6(path: str, product, weight, dist, slope, point: tuple[float, float]) -> None:
    """Two log–log contour panels: (a) ‖p‖_equal [mm], (b) d‖f‖/d‖p‖ [mN/m]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.8), dpi=120)
    panels = [
        (dist * 1e3, "equilibrium distance ‖p‖_equal [mm] (eq. 35)", "viridis", _MM_LEVELS),
        (-slope * 1e3, "−d‖f‖/d‖p‖ at equilibrium [mN/m] (eq. 36)", "magma", _SLOPE_LEVELS),
    ]
    for ax, (values, label, cmap, levels) in zip(axes, panels, strict=True):
        norm = LogNorm(values.min(), values.max())
        mesh = ax.pcolormesh(product, weight * 1e3, values, norm=norm, cmap=cmap, shading="auto")
        cs = ax.contour(product, weight * 1e3, values, levels=levels, colors="w", linewidths=0.7)
        ax.clabel(cs, fontsize=7, fmt="%.3g")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.plot(point[0], point[1] * 1e3, "r*", ms=12)
        ax.set_xlabel("‖m_a‖‖m_c‖ [A²·m⁴]")
        ax.set_ylabel("apparent weight ‖f_w‖ [mN]")
    d = equilibrium_distance(point[0], 1.0, point[1])
    s = force_slope(point[0], 1.0, point[1])
    fig.suptitle(
        f"Fig. 6: the paper's set-up (★) {point[0]:.2f} A²·m⁴, {point[1] * 1e3:.2g} mN: "
        f"{d * 1e3:.1f} mm, {s * 1e3:.2f} mN/m (paper 251 mm, −8 mN/m)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _scaled_rows(base: list[ForcePose], scaled: list[ForcePose], s: float) -> list[dict]:
    rows = []
    for b, p in zip(base, scaled, strict=True):
        rb, rp = float(np.linalg.norm(b.p_m)), float(np.linalg.norm(p.p_m))
        cos = float(b.p_m @ p.p_m) / (rb * rp)
        rows.append(
            {
                "number": p.number,
                "distance_m": rp,
                "distance_ratio": rp / rb,
                "expected_ratio": s**0.25,
                "direction_change_rad": math.acos(min(1.0, max(-1.0, cos))),
                "magnet_position_m": p.magnet_position_m.tolist(),
                "reachable": p.reachable,
                "sigma": None if math.isnan(p.sigma) else p.sigma,
            }
        )
    return rows


def scaling_report(
    out: Path, points: int, *, workers: int = 2, planes: tuple[str, ...] = ("yz", "xz")
) -> dict:
    """Write ``fig6_scaling.png`` and ``fig7_scaled_poses.png``; return the metrics."""
    from sim.analysis.jfa_map import NEAR_SINGULAR, jfa_report, reference_q
    from sim.analysis.jfa_plot import plot_jfa
    from sim.arm.model import ArmMagnet
    from sim.params import load_params

    params = load_params()
    m_a, m_c = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    weight = params.capsule.apparent_weight_n
    product = m_a * m_c
    grids = fig6_grids()
    plot_fig6(str(out / "fig6_scaling.png"), *grids, point=(product, weight))

    arm = ArmMagnet(params)
    down = np.array([0.0, 0.0, -1.0])
    report = jfa_report(arm, params, down, planes, points, workers=workers)
    q0, _ = reference_q(arm, params, down)
    scaled = {s: solve_force_poses(arm, params, down, scale=s, q_seed_rad=q0) for s in SCALES}
    plot_jfa(
        report.slices,
        report.poses,
        str(out / "fig7_scaled_poses.png"),
        "Fig. 7: force poses with ‖m_a‖‖m_c‖ ×1 (plain numbers), ×2, ×4, ×8 (ĥ = −z); "
        "J̃_FA⁺ does not depend on the scale",
        scaled=scaled,
    )
    d_eq = equilibrium_distance(m_a, m_c, weight)
    scaled_metrics = {}
    for s, poses in scaled.items():
        rows = _scaled_rows(report.poses, poses, s)
        scaled_metrics[f"x{s:g}"] = {
            "scale": s,
            "levitation_distance_m": rows[0]["distance_m"],
            "equilibrium_distance_eq35_m": equilibrium_distance(s * m_a, m_c, weight),
            "max_ratio_error": max(abs(r["distance_ratio"] - r["expected_ratio"]) for r in rows),
            "max_direction_change_rad": max(r["direction_change_rad"] for r in rows),
            "unreachable_forces": [p.number for p in poses if not p.reachable],
            "near_singular_forces": [p.number for p in poses if p.sigma > NEAR_SINGULAR],
            "poses": rows,
        }
    return {
        "product_a2m4": product,
        "apparent_weight_n": weight,
        "equilibrium_distance_m": d_eq,
        "force_slope_n_per_m": force_slope(m_a, m_c, weight),
        "paper": PAPER,
        "levitation_distance_down_m": report.metrics["levitation_distance_m"],
        "exponents": log_log_exponents(*grids),
        "unscaled_unreachable_forces": report.metrics["unreachable_forces"],
        "scaled": scaled_metrics,
        "grid": [points, points],
        "map_seconds": report.metrics["map_seconds"],
    }
