"""The paper's experiments (sec. 3): which maneuvers, which settings, what the paper found."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from sim.controller.capsule_controller import ControllerConfig
from sim.experiments.log import RunLog, run_metrics
from sim.experiments.plots import plot_paths, plot_timeseries
from sim.experiments.runner import RunSettings, run_maneuver, simulation_for
from sim.scenario.maneuvers import PAPER_MANEUVERS, ManeuverName
from sim.scenario.presets import SINGULAR_W3, find_singular_heading, make_maneuver

EXPERIMENTS = [m.value for m in PAPER_MANEUVERS]
RASTER_SPEEDS_MM_S = (2.0, 4.0, 8.0, 16.0)
SINGULAR_WEIGHTS = (1.0, 10.0, 20.0)

#: The paper's figures, for the summary table.
PAPER = {
    "rcm": {30.0: (2.8, 1.8), 60.0: (2.2, 1.2), 90.0: (2.1, 1.0)},
    "singular_levitation_max_error_mm": 1.5,
    "singular_j3_speed_deg_s": {10.0: 7.06, 20.0: 3.58},
}


@dataclass(frozen=True)
class Variant:
    """One run of an experiment: a label, the maneuver's keyword arguments and W."""

    label: str
    kwargs: dict
    weights: tuple[float, ...] | None = None


def variants(name: str) -> list[Variant]:
    """The runs an experiment consists of (the paper's settings)."""
    if name == ManeuverName.RASTER:
        return [Variant(f"{v:g} mm/s", {"speed_m_s": v / 1e3}) for v in RASTER_SPEEDS_MM_S]
    if name == ManeuverName.SINGULAR_LEVITATE:
        return [
            Variant(f"w3={w:g}", {"w3": w}, (1.0, 1.0, 1.0, w, 1.0, 1.0)) for w in SINGULAR_WEIGHTS
        ]
    if name in (ManeuverName.SINGULAR_TRANSITION, ManeuverName.SINGULAR_USHAPE):
        return [Variant(f"w3={SINGULAR_W3:g}", {"w3": SINGULAR_W3})]
    return [Variant(name, {})]


#: The paper's bound for its singularity experiments (Fig. 14: r = 60°/s).
PAPER_R_RAD_S = math.radians(60.0)
#: ... and its exact heading minimization: the damped cost would keep the weighted joint far
#: below r / w3, where Fig. 14 shows it truncated at the bound.
PAPER_HEADING_DAMPING = 0.0


def run_experiment(name: str, out: Path, settings: RunSettings) -> dict:
    """Run every variant of ``name``; write PNGs and return the metrics (also per variant)."""
    out.mkdir(parents=True, exist_ok=True)
    if name.startswith("singular"):
        if settings.r_rad_s is None:
            settings = replace(settings, r_rad_s=PAPER_R_RAD_S)
        if settings.heading_damping is None:
            settings = replace(settings, heading_damping=PAPER_HEADING_DAMPING)
    logs: dict[str, RunLog] = {}
    per_run: dict[str, dict] = {}
    wall_total = 0.0
    sim_total = 0.0
    for var in variants(name):
        sim = simulation_for(settings)
        maneuver = make_maneuver(name, sim.arm, sim.params, **var.kwargs)
        # The maneuver's W is the variant's on this arm's joints (make_maneuver's w3).
        weights = maneuver.weights if var.weights is not None else None
        log, wall = run_maneuver(sim, maneuver, settings, weights=weights)
        logs[var.label] = log
        if settings.mcap:
            from sim.experiments.mcap_log import run_file_name, run_metadata, write_run_mcap

            write_run_mcap(
                out / "runs" / run_file_name(var.label),
                log,
                sim.arm,
                sim.params.arm.flange_frame,
                run_metadata(name, var.label, settings),
            )
        per_run[var.label] = run_metrics(log, wall)
        wall_total += wall
        sim_total += per_run[var.label]["sim_seconds"]
    title = f"{name} ({settings.field_model.value} field, {settings.localization_hz:g} Hz, "
    title += f"σ {settings.noise_std_m * 1e3:g} mm"
    if settings.heading_sensing:
        title += f", closed-loop heading σ {math.degrees(settings.heading_noise_std_rad):g}°"
    title += ")"
    plot_paths(logs, title, out / "paths.png")
    singular = name.startswith("singular")
    plot_timeseries(logs, title, out / "timeseries.png", joints=singular)
    # Top level: the paper's headline run (4 mm/s raster, w3 = 20), else the only run.
    headline = {"raster": "4 mm/s", "singular-levitate": "w3=20"}.get(name, next(iter(per_run)))
    metrics = dict(per_run[headline])
    metrics.update(
        experiment=name,
        headline_run=headline,
        runs=per_run,
        sim_seconds=sim_total,
        wall_seconds=wall_total,
        settings={
            "localization_hz": settings.localization_hz,
            "noise_std_m": settings.noise_std_m,
            "field_model": settings.field_model.value,
            "seed": settings.seed,
            "control_rate_hz": settings.control_rate_hz,
            "settle_s": settings.settle_s,
            "r_deg_s": math.degrees(
                settings.r_rad_s if settings.r_rad_s is not None else ControllerConfig().r_rad_s
            ),
            "heading_damping": settings.heading_damping
            if settings.heading_damping is not None
            else ControllerConfig().heading_damping,
            "heading_sensing": settings.heading_sensing,
            "arm": sim.arm.name,
            "joints": sim.arm.joint_names,
            "heading_noise_deg": math.degrees(settings.heading_noise_std_rad)
            if settings.heading_sensing
            else None,
        },
    )
    if singular:
        sing = find_singular_heading(sim.arm, sim.params)  # the last run's model: cached scan
        metrics["singular_heading"] = sing.heading.tolist()
        metrics["singular_q5_deg_at_hover"] = sing.q5_deg
        metrics["singular_w_at_hover"] = sing.w
    return metrics


def rcm_rates(out: Path, settings: RunSettings) -> dict[float, dict]:
    """RCM at 30, 60, 90 Hz (Fig. 12)."""
    return {
        hz: run_experiment("rcm", out / f"rcm-{hz:g}hz", replace(settings, localization_hz=hz))
        for hz in (30.0, 60.0, 90.0)
    }
