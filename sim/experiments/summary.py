"""summary.md: our figures beside the paper's."""

from __future__ import annotations

import math

from sim.experiments.suite import PAPER


def _f(x: float, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def summary_markdown(results: dict[str, dict], rcm: dict[float, dict], settings) -> str:
    lines = [
        "# Experiments: magcap beside the paper",
        "",
        f"Truth field `{settings.field_model.value}`, localization noise σ = "
        f"{settings.noise_std_m * 1e3:g} mm per axis, control {settings.control_rate_hz:g} Hz, "
        f"seed {settings.seed}. Errors are true capsule position vs the reference.",
        "",
        "## RCM (Fig. 12)",
        "",
        "| localization | mean error [mm] | std [mm] | max [mm] | paper mean / std [mm] "
        "| heading error mean [°] |",
        "|---|---|---|---|---|---|",
    ]
    for hz, m in sorted(rcm.items()):
        pm, ps = PAPER["rcm"][hz]
        lines.append(
            f"| {hz:g} Hz | {_f(m['position_error_mm_mean'])} | {_f(m['position_error_mm_std'])} | "
            f"{_f(m['position_error_mm_max'])} | {pm} / {ps} | "
            f"{_f(m['heading_error_deg_mean'], 1)} |"
        )
    lines += ["", "## Every experiment", ""]
    lines += [
        "| experiment | run | mean [mm] | std [mm] | max [mm] | heading mean [°] | w min | "
        "J3 max [°/s] | wrist RMS [°/s] | sim s | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in results.items():
        for label, r in m["runs"].items():
            j3 = math.degrees(r["joint_speed_max_rad_s"][3])
            wrist = math.degrees(max(r["joint_speed_rms_rad_s"][3:]))  # the busiest wrist joint
            lines.append(
                f"| {name} | {label} | {_f(r['position_error_mm_mean'])} | "
                f"{_f(r['position_error_mm_std'])} | {_f(r['position_error_mm_max'])} | "
                f"{_f(r['heading_error_deg_mean'], 1)} | {_f(r['w_min'], 2)} | {_f(j3, 1)} | "
                f"{_f(wrist, 1)} | {_f(r['sim_seconds'], 0)} | {_f(r['wall_seconds'], 1)} |"
            )
    lev = results.get("singular-levitate")
    if lev:
        lines += [
            "",
            "## Singular levitation (Fig. 14)",
            "",
            f"Paper: error ≤ {PAPER['singular_levitation_max_error_mm']} mm; J3 truncated to "
            "7.06 °/s (w3 = 10) and 3.58 °/s (w3 = 20) with r = 60 °/s.",
            "",
            "| w3 | max error [mm] | J3 max [°/s] | r / w3 [°/s] |",
            "|---|---|---|---|",
        ]
        for label, r in lev["runs"].items():
            w3 = float(label.split("=")[1])
            lines.append(
                f"| {w3:g} | {_f(r['position_error_mm_max'])} | "
                f"{_f(math.degrees(r['joint_speed_max_rad_s'][3]), 2)} | {60.0 / w3:.2f} |"
            )
        lines.append("")
        lines.append(
            f"Singular heading found by scanning: {[round(x, 3) for x in lev['singular_heading']]}"
            f" (q5 = {lev['singular_q5_deg_at_hover']:.1f}° at the hover, w = "
            f"{lev['singular_w_at_hover']:.1f})."
        )
    return "\n".join(lines) + "\n"
