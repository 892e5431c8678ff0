"""Each registry arm's forward kinematics (its URDF, through pinocchio) against its maker's
published Denavit–Hartenberg table, on seeded random configurations.

The URDF and the maker's table may differ by a fixed base transform X (the URDF's root frame
in the maker's base frame) and a fixed tool transform Y (the tip frame in the maker's last DH
frame): F_urdf(q) = X F_dh(q) Y. X is written below, per arm, with the reason; Y is taken at
q = 0 and found to be the identity on every arm checked (asserted), so the tables agree with
the URDFs' tips too (Kinova's tip axes are turned from its last DH frame: its forward
kinematics below includes that fixed turn).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from sim.arm.model import build_chain
from sim.arm.registry import ArmName
from sim.params import load_params

PI = math.pi


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _tr(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def standard_dh(table, q) -> np.ndarray:
    """Standard (distal) DH: per row (a, α, d), T = Rz(θ) Tz(d) Tx(a) Rx(α), θ = q."""
    out = np.eye(4)
    for (a, alpha, d), qi in zip(table, q, strict=True):
        out = out @ _rz(qi) @ _tr(0, 0, d) @ _tr(a, 0, 0) @ _rx(alpha)
    return out


def modified_dh(table, q) -> np.ndarray:
    """Modified (proximal, Craig) DH: per row (a, α, d), T = Rx(α) Tx(a) Rz(θ) Tz(d); a last
    row without a joint (the flange) takes θ = 0."""
    out = np.eye(4)
    q = list(q) + [0.0] * (len(table) - len(q))
    for (a, alpha, d), qi in zip(table, q, strict=True):
        out = out @ _rx(alpha) @ _tr(a, 0, 0) @ _rz(qi) @ _tr(0, 0, d)
    return out


def _ur(d1, a2, a3, d4, d5, d6):
    return [(0, PI / 2, d1), (a2, 0, 0), (a3, 0, 0), (0, PI / 2, d4), (0, -PI / 2, d5), (0, 0, d6)]


#: The Kinova URDF's end-effector axes in Kinova's last DH frame (x along z6, y along −y6, z
#: along x6; no offset): the URDF's tip frame is turned from the table's.
KINOVA_TOOL = np.array([[0, 0, 1, 0], [0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1.0]])


def kinova_classic_dh(table, q) -> np.ndarray:
    """Kinova's classic (standard) DH of the Jaco² 6-DOF spherical wrist on the URDF's joint
    angles: θ = (−q1, q2 − π/2, q3 + π/2, q4, q5, q6), then the URDF's tip axes."""
    theta = (-q[0], q[1] - PI / 2, q[2] + PI / 2, q[3], q[4], q[5])
    return standard_dh(table, theta) @ KINOVA_TOOL


def _jaco2_spherical(d1, d2, d3, d4, d5, d6, e2):
    return [(0, PI / 2, d1), (d2, PI, 0), (0, PI / 2, -e2), (0, PI / 2, -(d3 + d4)),
            (0, PI / 2, 0), (0, PI, -(d5 + d6))]  # fmt: skip


# (forward kinematics, table, X, tolerance [m], why X and the tolerance).
TABLES = {
    # Universal Robots' published standard DH parameters (CB-series, "DH parameters for
    # calculations of kinematics and dynamics"). X = Rz(π): the ROS-Industrial URDF's
    # base_link is turned half a turn from the controller's base frame (its own "base" link).
    ArmName.UR3: (standard_dh, _ur(0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819),
                  _rz(PI), 1e-9, "base_link = UR base turned by π about z"),
    ArmName.UR5: (standard_dh, _ur(0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823),
                  _rz(PI), 1e-9, "base_link = UR base turned by π about z"),
    ArmName.UR10: (standard_dh, _ur(0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922),
                   _rz(PI), 1e-9, "base_link = UR base turned by π about z"),
    # Franka Emika's modified DH table (FCI documentation, "Robot and interface
    # specifications"), joints 1–7 and the flange F (d = 0.107 m). Same base frame.
    ArmName.PANDA: (modified_dh, [(0, 0, 0.333), (0, -PI / 2, 0), (0, PI / 2, 0.316),
                                  (0.0825, PI / 2, 0), (-0.0825, -PI / 2, 0.384),
                                  (0, PI / 2, 0), (0.088, PI / 2, 0), (0, 0, 0.107)],
                    np.eye(4), 1e-9, "same base frame"),
    # UFACTORY's standard DH table of the xArm7 (d1 = 267, d3 = 293, a3 = 52.5, a4 = 77.5,
    # d5 = 342.5, a6 = 76, d7 = 97 mm). Same base frame; the URDF writes π/2 as 1.5708 (off by
    # 3.7e-6 rad), which moves the flange by up to ≈ 5 µm: the check's tolerance says so.
    ArmName.XARM7: (standard_dh, [(0, -PI / 2, 0.267), (0, PI / 2, 0), (0.0525, PI / 2, 0.293),
                                  (0.0775, PI / 2, 0), (0, PI / 2, 0.3425), (0.076, -PI / 2, 0),
                                  (0, 0, 0.097)],
                    np.eye(4), 2e-5, "same base frame; the URDF's rpy 1.5708 for π/2"),
    # Kinova's classic DH table of the Jaco² 6-DOF spherical wrist (the j2s6s200 of the
    # registry): D1 = 275.5, D2 = 410, D3 = 207.3, D4 = D5 = 103.75, D6 = 160, e2 = 9.8 mm. Kinova's
    # guide prints D4 and D5 rounded to 103.8 mm; its own URDF (kinova-ros) gives 103.75, which
    # the table takes so that the check binds every other length and twist to 1e-9 m.
    # X = Rz(π/2): the URDF's root is turned a quarter turn about z from the table's base.
    ArmName.KINOVA: (kinova_classic_dh,
                     _jaco2_spherical(0.2755, 0.41, 0.2073, 0.10375, 0.10375, 0.16, 0.0098),
                     _rz(PI / 2), 1e-9, "base turned by π/2 about z"),
}  # fmt: skip


@pytest.mark.parametrize("name", list(TABLES))
def test_forward_kinematics_match_the_makers_dh_table(name: ArmName) -> None:
    fk, table, base, tol, _why = TABLES[name]
    model, tip = build_chain(load_params(arm=name).arm)
    data = model.createData()

    def urdf(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[tip].homogeneous.copy()

    zero = np.zeros(model.nq)
    tool = np.linalg.inv(fk(table, zero)) @ np.linalg.inv(base) @ urdf(zero)
    np.testing.assert_allclose(tool, np.eye(4), atol=max(tol, 1e-9))  # the tips agree
    rng = np.random.default_rng(21)
    lo = np.maximum(model.lowerPositionLimit, -PI)
    hi = np.minimum(model.upperPositionLimit, PI)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(lo, hi)
        worst = max(worst, float(np.abs(urdf(q)[:3, 3] - (base @ fk(table, q))[:3, 3]).max()))
    assert worst <= tol


def test_the_check_fails_on_a_wrong_table() -> None:
    """A link 1 mm too long in the UR5's table is caught (the check can fail)."""
    fk, table, base, _, _ = TABLES[ArmName.UR5]
    wrong = [row if i != 1 else (row[0] - 0.001, *row[1:]) for i, row in enumerate(table)]
    model, tip = build_chain(load_params(arm=ArmName.UR5).arm)
    data = model.createData()
    q = np.array([0.3, -1.0, 1.2, 0.4, -0.7, 0.2])
    pin.framesForwardKinematics(model, data, q)
    err = np.abs(data.oMf[tip].translation - (base @ fk(wrong, q))[:3, 3]).max()
    assert err > 1e-4
