"""The compiled plant step against an independent integrator of the same equations of motion.

The reference writes the continuous model of :mod:`sim.plant.capsule` again, in numpy, from its
documentation: Kirchhoff's equations with added mass and the Munk moment, linear + quadratic
drag per body axis (the rotational linear part raised by the oscillatory boundary layer), the
magnetic wrench from :mod:`sim.magnetics` (not the kernel's dipole sum), apparent weight; and
integrates it with scipy's ``solve_ivp`` (DOP853, tight tolerances) over segments without
contacts. The plant's semi-implicit Euler is first order: its error must be small and shrink in
proportion to the step.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim import magnetics as mg
from sim.plant.body_model import capsule_body
from sim.plant.capsule import CapsulePlant, heading_quaternion
from sim.plant.fields import FieldModel, MagnetState, make_field


def rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def equations(params, magnet: MagnetState):
    """dy/dt for y = (p [m], v [m/s] world, q wxyz world from body, ω [rad/s] body)."""
    b = capsule_body(params)
    m_a = params.actuator.dipole_moment_a_m2 * magnet.dipole
    mass = np.array([b.mass_transverse_kg, b.mass_transverse_kg, b.mass_axial_kg])
    inertia = np.array(
        [b.inertia_transverse_kg_m2, b.inertia_transverse_kg_m2, b.inertia_axial_kg_m2]
    )
    weight = np.array([0.0, 0.0, -b.apparent_weight_n])

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        p, v, q, w = y[:3], y[3:6], y[6:10], y[10:]
        r = rotation(q)
        m_c = b.moment_a_m2 * r[:, 2]
        rel = p - magnet.position_m
        h = mg.dipole_field(rel, m_a)
        force = mg.magnetic_force(rel, m_a, m_c) + weight
        torque = mg.magnetic_torque(rel, m_a, m_c)
        v_b, f_b, t_b = r.T @ v, r.T @ force, r.T @ torque
        big_p, big_l = mass * v_b, inertia * w
        k_rot = mg.MU0 * b.moment_a_m2 * np.linalg.norm(h) / b.inertia_transverse_kg_m2
        rot_lin = b.rot_drag_linear_transverse * (1.0 + b.rot_boundary_layer_gain_s05 * k_rot**0.25)
        c_rot = np.array([rot_lin + b.rot_drag_quadratic_transverse * np.hypot(w[0], w[1])] * 2
                         + [b.rot_drag_linear_axial])  # fmt: skip
        c_t = b.drag_linear_transverse + b.drag_quadratic_transverse * np.hypot(v_b[0], v_b[1])
        c_lin = np.array([c_t, c_t, b.drag_linear_axial + b.drag_quadratic_axial * abs(v_b[2])])
        w_dot = (t_b - np.cross(w, big_l) - np.cross(v_b, big_p) - c_rot * w) / inertia
        v_b_dot = (f_b - np.cross(w, big_p) - c_lin * v_b) / mass
        v_dot = r @ (v_b_dot + np.cross(w, v_b))  # the world acceleration
        qw, qx, qy, qz = q
        q_dot = 0.5 * np.array(
            [
                -qx * w[0] - qy * w[1] - qz * w[2],
                qw * w[0] + qy * w[2] - qz * w[1],
                qw * w[1] - qx * w[2] + qz * w[0],
                qw * w[2] + qx * w[1] - qy * w[0],
            ]
        )
        return np.concatenate([v, v_dot, q_dot, w_dot])

    return rhs


CASES = {
    # Mid-tank, the magnet 21 cm above and 1 cm aside, the capsule tilted and moving.
    "rocking": {
        "offset": (0.01, 0.0, 0.21),
        "heading": (0.3, 0.0, -1.0),
        "v": (0.01, -0.005, 0.0),
        "w": (2.0, -1.0, 0.5),
    },
    # The magnet beside and tilted, the capsule pointing sideways and spinning about its axis.
    "sideways": {
        "offset": (0.05, 0.03, 0.19),
        "heading": (1.0, 0.2, -0.3),
        "v": (0.0, 0.0, 0.005),
        "w": (0.5, 3.0, 4.0),
        "dipole": (0.5, 0.0, -1.0),
    },
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_step_converges_to_the_reference_at_first_order(params, case) -> None:
    spec = CASES[case]
    centre = np.asarray(params.scene.tank_center_m, dtype=float)
    dipole = np.asarray(spec.get("dipole", (0.0, 0.0, -1.0)))
    magnet = MagnetState(centre + np.asarray(spec["offset"]), dipole / np.linalg.norm(dipole))
    heading = np.asarray(spec["heading"]) / np.linalg.norm(spec["heading"])
    duration = 0.4
    q0 = np.array(heading_quaternion(heading))
    w_body = rotation(q0).T @ np.asarray(spec["w"])
    y0 = np.concatenate([centre, spec["v"], q0, w_body])
    ref = solve_ivp(
        equations(params, magnet), (0.0, duration), y0, method="DOP853", rtol=1e-11, atol=1e-13
    )
    assert ref.success
    p_ref, q_ref = ref.y[:3, -1], ref.y[6:10, -1]
    h_ref = rotation(q_ref)[:, 2]

    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        plant = CapsulePlant(params, make_field(FieldModel.DIPOLE, params), dt_s=dt)
        plant.reset(centre, heading, velocity_m_s=spec["v"], angular_velocity_rad_s=spec["w"])
        plant.step(magnet, round(duration / dt))
        s = plant.state
        assert np.linalg.norm(plant.last_force_n.contact) == 0.0  # no contact: the same model
        errors.append(
            (np.linalg.norm(s.position_m - p_ref), np.arccos(min(1.0, s.heading @ h_ref)))
        )
    moved = np.linalg.norm(p_ref - centre)
    turned = np.arccos(min(1.0, h_ref @ heading))
    assert moved > 1e-3 and turned > 0.05  # a real motion, not a state at rest
    (p1, a1), (p2, a2), (p3, a3) = errors
    print(
        f"{case}: position error {p1:.2e} {p2:.2e} {p3:.2e} m, heading {a1:.2e} {a2:.2e} {a3:.2e}"
    )
    assert p1 < 0.02 * moved and a1 < 0.02 * turned  # close at the plant's own 1 kHz
    for coarse, fine in ((p1, p2), (p2, p3), (a1, a2), (a2, a3)):
        assert 1.6 < coarse / fine < 2.5  # first order: half the step, half the error
