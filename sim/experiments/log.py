"""A run's log (one row per control tick) and the metrics computed from it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class RunLog:
    """Per-tick records of a closed-loop run; positions [m], headings unit, speeds [rad/s]."""

    t_s: list[float] = field(default_factory=list)
    p_true_m: list[np.ndarray] = field(default_factory=list)
    p_est_m: list[np.ndarray] = field(default_factory=list)
    p_ref_m: list[np.ndarray] = field(default_factory=list)
    h_true: list[np.ndarray] = field(default_factory=list)
    h_ref: list[np.ndarray] = field(default_factory=list)
    h_est: list[np.ndarray] = field(default_factory=list)
    magnet_m: list[np.ndarray] = field(default_factory=list)
    w: list[float] = field(default_factory=list)
    q_rad: list[np.ndarray] = field(default_factory=list)
    qd_rad_s: list[np.ndarray] = field(default_factory=list)
    sacrificed: list[bool] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


def heading_errors_deg(h_true: np.ndarray, h_ref: np.ndarray) -> np.ndarray:
    cos = np.clip(np.einsum("ni,ni->n", h_true, h_ref), -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def run_metrics(log: RunLog, wall_seconds: float) -> dict[str, float | list[float]]:
    """The metrics the experiments report (keys named in the issue)."""
    a = log.arrays()
    err_mm = np.linalg.norm(a["p_true_m"] - a["p_ref_m"], axis=1) * 1e3
    herr = heading_errors_deg(a["h_true"], a["h_ref"])
    sim_s = float(a["t_s"][-1] - a["t_s"][0]) if len(a["t_s"]) > 1 else 0.0
    extra = {}
    if len(a["h_est"]):  # closed-loop heading: how well the filter knew the heading
        est = heading_errors_deg(a["h_est"], a["h_true"])
        extra = {
            "heading_estimate_error_deg_mean": float(est.mean()),
            "heading_estimate_error_deg_max": float(est.max()),
        }
    return {
        "position_error_mm_mean": float(err_mm.mean()),
        "position_error_mm_std": float(err_mm.std()),
        "position_error_mm_max": float(err_mm.max()),
        "heading_error_deg_mean": float(herr.mean()),
        "heading_error_deg_max": float(herr.max()),
        "w_min": float(a["w"].min()),
        "w_mean": float(a["w"].mean()),
        "heading_sacrificed_fraction": float(np.mean(a["sacrificed"])),
        "joint_speed_max_rad_s": np.abs(a["qd_rad_s"]).max(axis=0).tolist(),
        "joint_speed_rms_rad_s": np.sqrt(np.mean(np.square(a["qd_rad_s"]), axis=0)).tolist(),
        "sim_seconds": sim_s,
        "wall_seconds": wall_seconds,
        "realtime_factor": sim_s / wall_seconds if wall_seconds > 0 else math.inf,
        **extra,
    }
