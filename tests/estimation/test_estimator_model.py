"""The EKF's acceleration model: eq. (8) force + apparent weight − drag, over the mass."""

from __future__ import annotations

import numpy as np
import pytest

from sim import magnetics as mg
from sim.estimation.estimator_model import ModelAcceleration
from sim.params import load_params
from sim.plant.body_model import capsule_body
from tests.conftest import random_unit


@pytest.fixture(scope="module")
def setup():
    params = load_params()
    body = capsule_body(params)
    return params, body, ModelAcceleration(params, body)


def reference(params, body, magnet_p, dipole, p, v) -> np.ndarray:
    """The model written out with the checked numpy functions of sim.magnetics."""
    f = mg.aligned_force(
        p - magnet_p, dipole, params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    )
    f = f + np.array([0.0, 0.0, -params.capsule.apparent_weight_n])
    speed = np.linalg.norm(v)
    drag = (body.drag_linear_transverse + body.drag_quadratic_transverse * speed) * v
    return (f - drag) / body.mass_transverse_kg


def test_acceleration_and_jacobians_match_reference_and_finite_differences(setup) -> None:
    params, body, _ = setup
    rng = np.random.default_rng(11)
    for _ in range(40):
        magnet_p = np.array([0.45, 0.0, 0.05]) + rng.uniform(-0.02, 0.02, 3)
        dipole = random_unit(rng, 1)[0]
        p = magnet_p + random_unit(rng, 1)[0] * rng.uniform(0.1, 0.3)
        v = rng.normal(0.0, 0.01, 3)
        model = ModelAcceleration(params, body)  # a fresh ∂a/∂p, not one reused nearby
        model.set_magnet(magnet_p, dipole)
        a, da_dp, da_dv = model(p, v)
        np.testing.assert_allclose(a, reference(params, body, magnet_p, dipole, p, v), rtol=1e-12)
        for k in range(3):
            e = np.zeros(3)
            h_p, h_v = 1e-6, 1e-7
            e[k] = 1.0
            fd_p = (
                reference(params, body, magnet_p, dipole, p + h_p * e, v)
                - reference(params, body, magnet_p, dipole, p - h_p * e, v)
            ) / (2 * h_p)
            fd_v = (
                reference(params, body, magnet_p, dipole, p, v + h_v * e)
                - reference(params, body, magnet_p, dipole, p, v - h_v * e)
            ) / (2 * h_v)
            scale_p, scale_v = np.abs(da_dp).max(), np.abs(da_dv).max()
            np.testing.assert_allclose(da_dp[:, k], fd_p, atol=1e-6 * scale_p)
            np.testing.assert_allclose(da_dv[:, k], fd_v, atol=1e-6 * scale_v)


def test_wild_estimate_predicts_without_the_magnet(setup) -> None:
    params, body, model = setup
    model.set_magnet(np.array([0.45, 0.0, 0.05]), np.array([0.0, 0.0, -1.0]))
    for p, v in ((np.array([0.45, 0.0, 0.04]), np.zeros(3)), (np.zeros(3), np.full(3, 5.0))):
        a, da_dp, da_dv = model(p, v)
        expected = -params.capsule.apparent_weight_n / body.mass_transverse_kg
        np.testing.assert_allclose(a, [0.0, 0.0, expected])
        assert not da_dp.any() and not da_dv.any()
