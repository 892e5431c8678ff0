"""The controller: the constrained least-squares step (23)-(25) and the capsule controller.

``sim.controller.solve_step`` is the name outside programs call; it lives in
:mod:`sim.controller.lsq`.
"""

from sim.controller.lsq import StepSolution, StepStatus, singularity_metric, solve_step

__all__ = ["StepSolution", "StepStatus", "singularity_metric", "solve_step"]
