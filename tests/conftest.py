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


#: Test folders whose tests share expensive session fixtures (a backend, console and Chromium;
#: the exam's planned tours): under pytest-xdist each runs on one worker (``--dist loadgroup``)
#: rather than every worker building its own.
SHARED_FIXTURE_GROUPS = ("browser", "exam")


def _uses_module_fixture(item: pytest.Item) -> bool:
    """Whether ``item`` uses a module- or class-scoped fixture (a backend, a planned tour)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(
        d.scope in ("module", "class") for defs in info.name2fixturedefs.values() for d in defs
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Groups for ``--dist loadgroup``: a shared folder's tests on one worker; a module whose
    tests share a module fixture on one worker too (else each worker starts its own backend,
    and one of them sees only a few of the module's tests)."""
    for item in items:
        parts = item.path.parts
        rel = parts[parts.index("tests") :]
        group = next((g for g in SHARED_FIXTURE_GROUPS if g in rel), None)
        if group is None and _uses_module_fixture(item):
            group = "/".join(rel)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
