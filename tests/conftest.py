"""Shared fixtures: the parameter set and the arm model, built once per test session."""

from __future__ import annotations

import numpy as np
import pytest

from sim.arm.model import ArmMagnet
from sim.params import Params, load_params


@pytest.fixture(scope="session")
def params() -> Params:
    return load_params()


@pytest.fixture(scope="session")
def arm(params: Params) -> ArmMagnet:
    return ArmMagnet(params)


def random_unit(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    v = rng.normal(size=(3,) if n is None else (n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def tangent_basis(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal tangent vectors of the unit sphere at ``m``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(m[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(m, helper)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(m, t1)


def along_sphere(m: np.ndarray, t: np.ndarray, eps: float) -> np.ndarray:
    """The unit vector reached from ``m`` by the tangent step ``eps * t`` (retraction)."""
    x = m + eps * t
    return x / np.linalg.norm(x)
