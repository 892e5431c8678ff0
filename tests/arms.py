"""Each registry arm built once per test session (placing an arm runs IK from many seeds)."""

from __future__ import annotations

import functools

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.registry import ArmName
from sim.params import Params, load_params


@functools.cache
def arm_of(name: ArmName) -> tuple[ArmMagnet, Params]:
    """The arm ``name`` (the parameter file's, with that arm) and its parameters."""
    params = load_params(arm=name)
    return ArmMagnet(params), params


def random_q(arm: ArmMagnet, rng: np.random.Generator) -> np.ndarray:
    """Joint angles drawn uniformly within the limits (at most ±π) [rad]."""
    return rng.uniform(np.maximum(arm.q_lower_rad, -np.pi), np.minimum(arm.q_upper_rad, np.pi))
