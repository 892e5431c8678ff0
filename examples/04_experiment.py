"""04 — One of the paper's experiments in a few lines: the RCM maneuver at 30 Hz (Fig. 12).

python examples/04_experiment.py
"""

from sim.experiments.log import run_metrics
from sim.experiments.runner import RunSettings, run_maneuver, simulation_for
from sim.scenario.presets import make_maneuver

settings = RunSettings(localization_hz=30.0, noise_std_m=0.0005, seed=0)
sim = simulation_for(settings)
maneuver = make_maneuver("rcm", sim.arm, sim.params)
log, wall_s = run_maneuver(sim, maneuver, settings)
m = run_metrics(log, wall_s)
print(
    f"RCM at 30 Hz: mean error {m['position_error_mm_mean']:.2f} mm (paper: 2.8 mm), "
    f"max {m['position_error_mm_max']:.2f} mm, heading {m['heading_error_deg_mean']:.1f}°"
)
print(f"{m['sim_seconds']:.0f} s simulated in {wall_s:.1f} s")
