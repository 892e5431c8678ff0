"""Figures of the physics core: one configuration's force and actuation Jacobian, the plant's
truth fields on their fast path, and one plant step in the tank."""

from __future__ import annotations

import numpy as np

from bench.timing import median_us
from sim import magnetics as mg
from sim.arm.model import ArmMagnet
from sim.params import load_params
from sim.plant.capsule import CapsulePlant
from sim.plant.fields import FieldModel, MagnetState, magnet_state, make_field

KEYS = {
    "dipole_force_us_p50": "point-dipole force on the capsule, one configuration [µs]",
    "aligned_force_us_p50": "aligned-capsule force f_m (eq. 6 with eq. 7) [µs]",
    "actuation_jacobian_us_p50": "actuation Jacobian J_F (eq. 10), one configuration [µs]",
    "field_fast_us_dipole_p50": "the plant's point-dipole wrench on floats, one call [µs]",
    "field_fast_us_distorted_p50": "the distorted truth field's wrench on floats, one call [µs]",
    "plant_step_us_tank_free_p50": "one 1 kHz plant step, capsule levitating (dipole) [µs]",
    "plant_step_us_tank_floor_p50": "one plant step, capsule resting on the tank's floor [µs]",
}


def run() -> dict[str, float]:
    params = load_params()
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    p = np.array([0.012, -0.020, -0.231])
    m_hat = np.array([0.0, 0.6, -0.8])
    m_a, m_c = m_hat * ma, np.array([0.0, 0.0, -mc])
    return {
        "dipole_force_us_p50": median_us(lambda: mg.magnetic_force(p, m_a, m_c)),
        "aligned_force_us_p50": median_us(lambda: mg.aligned_force(p, m_hat, ma, mc)),
        "actuation_jacobian_us_p50": median_us(lambda: mg.actuation_jacobian(p, m_hat, ma, mc)),
        **_plant_figures(params),
    }


def _plant_figures(params) -> dict[str, float]:
    arm = ArmMagnet(params)
    state = magnet_state(arm, arm.q_home_rad + np.array([0.2, -0.1, 0.15, 0.3, -0.4, 0.5]))
    pc = state.position_m + np.array([0.0, 0.0, -0.22])
    args = (*pc.tolist(), 0.0, 0.0, -params.capsule.dipole_moment_a_m2)
    out = {}
    for model in (FieldModel.DIPOLE, FieldModel.DISTORTED):
        field = make_field(model, params)
        out[f"field_fast_us_{model.value}_p50"] = median_us(
            lambda f=field: f.force_torque_fast(state, *args)
        )
    # The capsule levitating below the magnet at the equilibrium distance, or on the floor.
    down = np.array([0.0, 0.0, -1.0])
    centre = np.asarray(params.scene.tank_center_m)
    r_eq = mg.equilibrium_distance(
        params.actuator.dipole_moment_a_m2,
        params.capsule.dipole_moment_a_m2,
        params.capsule.apparent_weight_n,
    )
    above = MagnetState(
        centre + [0, 0, r_eq], down, np.array([[0.45, 0.0, 0.2], [0.45, 0.0, 0.09]])
    )
    for label, pos, heading in (("free", centre, down), ("floor", None, None)):
        plant = CapsulePlant(params, make_field(FieldModel.DIPOLE, params))
        plant.reset(pos, heading)
        out[f"plant_step_us_tank_{label}_p50"] = median_us(lambda p=plant: p.step(above))
    return out
