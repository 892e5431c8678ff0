"""The gate's prediction as a value: what :func:`sim.gate.predict_path` (the Python reference)
and :class:`sim.gate_kernel.CompiledPredictor` (the same iteration compiled) both return, and
the settling tolerances both use.

It lies below both modules, so that neither imports the other for these names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Force balance counts as reached below this fraction of the apparent weight.
FORCE_TOLERANCE = 1e-3
#: The arm counts as settled when no joint moves more than this per tick [rad].
SETTLED_STEP_RAD = 3e-4


@dataclass(frozen=True)
class PathPrediction:
    """The controller's predicted way to a target, one entry per control period.

    Attributes:
        q_path_rad: (n + 1, n joints) joint angles, the start first [rad].
        p_path_m: (n + 1, 3) the capsule position assumed at each of them [m].
        magnet_path_m: (n + 1, 3) the magnet's centre at each of them [m].
        q_rad: The predicted holding configuration (the last of ``q_path_rad``) [rad].
        converged: Force balance was reached (heading may be given up near a singularity).
        w: w at ``q_rad`` (holding the target).
        w_min_along: Smallest w on the way, the end included.
        w_start: w at the start of the way.
        force_error_n: Remaining ‖f‖ [N] at ``q_rad``.
        heading_error_rad: Remaining heading error [rad].
        p_norm_m: ‖p‖ at ``q_rad`` [m].
        p_norm_min_m: Smallest ‖p‖ on the way [m].
    """

    q_path_rad: np.ndarray
    p_path_m: np.ndarray
    magnet_path_m: np.ndarray
    q_rad: np.ndarray
    converged: bool
    w: float
    w_min_along: float
    w_start: float
    force_error_n: float
    heading_error_rad: float
    p_norm_m: float
    p_norm_min_m: float

    @classmethod
    def of_way(
        cls,
        q_path_rad: np.ndarray,
        p_path_m: np.ndarray,
        magnet_path_m: np.ndarray,
        *,
        force_tolerance_n: float,
        force_error_n: float,
        heading_error_rad: float,
        w: float,
        w_min_along: float,
        w_start: float,
        p_norm_m: float,
        p_norm_min_m: float,
    ) -> PathPrediction:
        """The prediction of a way whose last configuration holds the target (the Python loop
        and the compiled one both end here): converged when ‖f‖ < 10 × the settling tolerance."""
        q_path_rad = np.asarray(q_path_rad, dtype=float)
        return cls(
            q_path_rad=q_path_rad,
            p_path_m=np.asarray(p_path_m, dtype=float),
            magnet_path_m=np.asarray(magnet_path_m, dtype=float),
            q_rad=q_path_rad[-1].copy(),
            converged=force_error_n < 10 * force_tolerance_n,
            w=w,
            w_min_along=w_min_along,
            w_start=w_start,
            force_error_n=force_error_n,
            heading_error_rad=heading_error_rad,
            p_norm_m=p_norm_m,
            p_norm_min_m=p_norm_min_m,
        )

    @property
    def magnet_z_min_m(self) -> float:
        """Lowest magnet centre on the way [m]."""
        return float(self.magnet_path_m[:, 2].min())

    @property
    def ticks(self) -> int:
        return len(self.q_path_rad) - 1


HoldingPrediction = PathPrediction
"""The name the scans and the tests used for a prediction of a holding configuration."""


__all__ = ["FORCE_TOLERANCE", "SETTLED_STEP_RAD", "HoldingPrediction", "PathPrediction"]
