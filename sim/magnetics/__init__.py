"""Magnetics of the point dipole (the paper's eqs. 1, 5-10, 16, 19, 35-36) and its compiled kernels.

The public API lives in :mod:`sim.magnetics.dipole`; it is re-exported here because outside
programs call ``sim.magnetics.dipole_field`` and friends by these names.
"""

from sim.magnetics.dipole import (
    MU0,
    actuation_jacobian,
    actuation_map,
    actuator_heading,
    aligned_force,
    aligned_heading,
    dipole_field,
    equilibrium_distance,
    force_slope,
    gamma,
    linearization_single,
    magnetic_force,
    magnetic_torque,
    nondimensional_jacobian,
    skew,
)

__all__ = [
    "MU0",
    "actuation_jacobian",
    "actuation_map",
    "actuator_heading",
    "aligned_force",
    "aligned_heading",
    "dipole_field",
    "equilibrium_distance",
    "force_slope",
    "gamma",
    "linearization_single",
    "magnetic_force",
    "magnetic_torque",
    "nondimensional_jacobian",
    "skew",
]
