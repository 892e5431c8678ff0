"""summary.md: our figures beside the paper's."""

from __future__ import annotations

import math

from sim.experiments.suite import PAPER

#: Where ``all --heading-sensing`` writes the closed-loop runs, under the output folder.
CLOSED_LOOP_DIR = "closed-loop"


def _f(x: float, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _wrist_deg_s(run: dict) -> float:
    return math.degrees(max(run["joint_speed_rms_rad_s"][3:]))  # the busiest wrist joint


def comparison_markdown(open_loop: dict[str, dict], closed: dict[str, dict], settings) -> list[str]:
    """Open-loop (the paper) and closed-loop heading runs side by side, every run."""
    lines = [
        "",
        "## Open loop vs closed-loop heading",
        "",
        f"Closed loop: the localizer also measures heading (σ "
        f"{math.degrees(settings.heading_noise_std_rad):g}° per axis, same rate, latency and "
        "dropouts as the position), the heading filter estimates it, and the step's heading rows "
        "are driven by the PI law on the error between the target and the estimate. Same seed "
        f"and position noise. Closed-loop metrics: `{CLOSED_LOOP_DIR}/<experiment>/metrics.json`.",
        "",
        "| experiment | run | mean [mm] open / closed | heading mean [°] open / closed | "
        "heading max [°] open / closed | estimate error [°] | wrist RMS [°/s] open / closed | "
        "heading given up open / closed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, m in open_loop.items():
        c = closed.get(name)
        if c is None:
            continue
        for label, r in m["runs"].items():
            k = c["runs"].get(label)
            if k is None:
                continue
            lines.append(
                f"| {name} | {label} | {_f(r['position_error_mm_mean'])} / "
                f"{_f(k['position_error_mm_mean'])} | {_f(r['heading_error_deg_mean'], 1)} / "
                f"{_f(k['heading_error_deg_mean'], 1)} | {_f(r['heading_error_deg_max'], 1)} / "
                f"{_f(k['heading_error_deg_max'], 1)} | "
                f"{_f(k.get('heading_estimate_error_deg_mean'), 2)} | "
                f"{_f(_wrist_deg_s(r), 1)} / {_f(_wrist_deg_s(k), 1)} | "
                f"{_f(100 * r['heading_sacrificed_fraction'], 0)} % / "
                f"{_f(100 * k['heading_sacrificed_fraction'], 0)} % |"
            )
    return lines


def summary_markdown(
    results: dict[str, dict],
    rcm: dict[float, dict],
    settings,
    closed: dict[str, dict] | None = None,
) -> str:
    """The summary of ``all`` (open loop); ``closed``: the closed-loop results to compare."""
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
            wrist = _wrist_deg_s(r)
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
    if closed:
        lines += comparison_markdown(results, closed, settings)
    return "\n".join(lines) + "\n"
