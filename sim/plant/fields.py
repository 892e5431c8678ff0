"""Truth field models: what the simulated plant feels (the controller always uses the dipole).

One narrow contract, :class:`TruthField`, with three models (:class:`FieldModel`):

* ``DIPOLE`` — the point dipole of :mod:`sim.magnetics.dipole` (eq. 1), what the controller assumes.
* ``CYLINDER`` — the real 31.75 × 31.75 mm axially magnetized N42 cylinder, exact field by
  magpylib (Derby & Olbert 2010); see :mod:`sim.plant.field_cylinder`.
* ``DISTORTED`` — the point dipole plus the field of the steel in the arm's wrist, magnetized by
  the actuator (the paper's sec. 3, Fig. 13).

DISTORTED model. Each wrist drive is a soft-iron body at a point x_i of the wrist (joint frame and
offset in ``[distortion]`` of ``assets/params.toml``), magnetized by the actuator's field there:
m_i = α_i H_a(x_i), with α_i [m³] an effective susceptibility-volume (a sphere of radius R and
permeability μr has α = 4πR³ (μr − 1)/(μr + 2), → 4πR³ for soft iron: its own demagnetization
caps the induced M at 3H). The induced dipoles' fields add to the actuator's. Defaults:

* wrist_3's output drive, on the tool axis 40 mm behind the magnet's centre (14 mm behind the
  flange), α = 8.4e-5 m³ (a soft-iron sphere of R = 19 mm); H there ≈ 6.5e4 A/m on the axis, so
  m ≈ 5.4 A·m² (a fifth of ‖m_a‖) — M ≈ 2e5 A/m, far below saturation (≈ 1.7e6 A/m);
* wrist_2's drive at the middle of its link (≈ 120 mm from the magnet, 47 mm off the tool
  axis), α = 5e-5 m³ (R = 16 mm), m ≈ 0.1 A·m².

Left out: mutual induction between the steel bodies and back onto the actuator, the capsule's
field on the steel (its moment is 200× smaller), saturation, remanence of the steel. The α are
fitted, not measured: they make the levitation point move as the paper reports for Fig. 13.

Measured shift (``tests/plant/test_fields.py::test_distortion_shifts_levitation_like_fig13``): the
arm
is put where the point dipole predicts levitation at the tank centre, magnet straight above
(IK by :func:`sim.arm.ik.solve_magnet_ik`; heading by eq. 19's generalization
:func:`sim.magnetics.dipole.actuator_heading`), and the truth equilibrium — total force (magnetic +
apparent weight) zero, capsule aligned with the truth field — is found by root-finding:

    ===============  ==========  ==================================  ==============
    capsule heading  ‖p‖ [mm]    truth − dipole equilibrium [mm]     paper, Fig. 13
    ===============  ==========  ==================================  ==============
    −z (down)        250.9       (0, 0, −7.0): 7.0                   ≈ 7 mm
    −y (sideways)    211.0       (0, +20.7, −8.4): 22.3              ≈ 21 mm
    +y (sideways)    211.0       (0, −20.7, −8.4): 22.3              (similar)
    ===============  ==========  ==================================  ==============

Pointing down the induced dipole sits on the axis and only strengthens the pull (the capsule
hangs lower, by δf / (4 ‖f_w‖ / ‖p‖)). Sideways, the dipole field's lateral force has zero
slope at the symmetric point (∂f_y/∂y = 0, f_y ∝ −y³), so the small lateral force from the
offset steel moves the equilibrium by its cube root: a few µN give ≈ 20 mm. That is why the
paper sees the largest error there.

Frames and units: world frame (the arm's base, z up); positions [m]; H [A/m]; moments [A·m²];
forces [N]; torques [N·m].

Cost of :meth:`TruthField.force_torque_fast` (one configuration): DIPOLE and DISTORTED are
compiled sums of point dipoles; CYLINDER evaluates 7 magpylib field points (central
differences), far dearer (the bench's ``sim_realtime_factor_cylinder``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin

from sim.arm.model import ArmMagnet
from sim.errors import (
    InvalidInputError,
    OutOfRangeError,
    ShapeError,
    ZeroVectorError,
)
from sim.magnetics.dipole import MU0, dipole_field, magnetic_force
from sim.magnetics.dipole_fast import dipole_h, wrench_and_field
from sim.params import DistortionParams, Params, load_params
from sim.plant.capsule_kernel import dipole_sum
from sim.plant.field_model import FieldModel, MagnetState, TruthField
from sim.validation import positive_scalar, vector3


@functools.cache
def _default_distortion() -> DistortionParams:
    return load_params().distortion


def magnet_state(
    arm: ArmMagnet, q: np.ndarray, distortion: DistortionParams | None = None
) -> MagnetState:
    """The :class:`MagnetState` at joint angles ``q`` [rad], from one pinocchio FK pass.

    ``distortion`` names the wrist points (default: the default parameter file's
    ``[distortion]`` section); their world positions are ``data.oMi[joint] * offset``.
    """
    q = arm.check_q(q)
    dist = _default_distortion() if distortion is None else distortion
    model, data = arm.model, arm.data
    pin.forwardKinematics(model, data, q)
    oMf = pin.updateFramePlacement(model, data, arm.magnet_frame_id)
    points = np.empty((len(dist.points()), 3))
    for i, (joint_id, offset) in enumerate(_wrist_joints(model, dist)):
        oMi = data.oMi[joint_id]
        points[i] = oMi.rotation @ offset + oMi.translation
    return MagnetState(oMf.translation, oMf.rotation[:, 2], points)


_WRIST_CACHE: dict[tuple[int, DistortionParams], tuple[tuple[int, np.ndarray], ...]] = {}


def _wrist_joints(model: pin.Model, dist: DistortionParams) -> tuple[tuple[int, np.ndarray], ...]:
    """(joint id, offset) per wrist point, looked up once per model and distortion."""
    key = (id(model), dist)
    if key not in _WRIST_CACHE:
        _WRIST_CACHE[key] = tuple(
            (model.njoints - from_last, np.asarray(offset, dtype=float))
            for from_last, offset, _ in dist.points()
        )
    return _WRIST_CACHE[key]


class DipoleField:
    """The point dipole of :mod:`sim.magnetics.dipole` (eq. 1): the controller's model, as the
    truth."""

    model = FieldModel.DIPOLE

    def __init__(self, moment_a_m2: float) -> None:
        self.moment_a_m2 = positive_scalar("moment_a_m2", moment_a_m2)
        self._cache_state: MagnetState | None = None
        self._cache_array = np.zeros((0, 6))

    def field(self, state: MagnetState, points_m: np.ndarray) -> np.ndarray:
        pts = vector3("points_m", points_m)
        return dipole_field(pts - state.position_m, self.moment_a_m2 * state.dipole)

    def force_torque(
        self, state: MagnetState, capsule_position_m: np.ndarray, capsule_moment_a_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        pc = vector3("capsule_position_m", capsule_position_m)
        mc = vector3("capsule_moment_a_m2", capsule_moment_a_m2)
        p = pc - state.position_m
        m_a = self.moment_a_m2 * state.dipole
        h = dipole_field(p, m_a)
        return magnetic_force(p, m_a, mc), MU0 * np.cross(mc, h)

    def source_array(self, state: MagnetState) -> np.ndarray:
        """The actuator as the one row (x, y, z, m_x, m_y, m_z) of
        :mod:`sim.plant.capsule_kernel`."""
        if state is not self._cache_state:
            k = self.moment_a_m2
            dx, dy, dz = state._ma
            self._cache_state = state
            self._cache_array = np.array([[*state._pa, k * dx, k * dy, k * dz]])
        return self._cache_array

    def force_torque_fast(self, state, px, py, pz, mx, my, mz):
        return _sources_wrench(self.source_array(state), px, py, pz, mx, my, mz)


def _sources_wrench(sources, px, py, pz, mx, my, mz):
    """``force_torque_fast`` of a sum of point dipoles (compiled, see
    :mod:`sim.plant.capsule_kernel`)."""
    fx, fy, fz, hx, hy, hz, ok = dipole_sum(sources, px, py, pz, mx, my, mz)
    if not ok:
        raise ZeroVectorError("p", (px, py, pz), "a point away from every dipole source")
    return wrench_and_field(fx, fy, fz, hx, hy, hz, mx, my, mz)


class DistortedField:
    """Point dipole plus induced dipoles m_i = α_i H_a(x_i) at the wrist points (module docstring).

    Args:
        moment_a_m2: ‖m_a‖ [A·m²].
        alphas_m3: α_i [m³] per wrist point of :class:`MagnetState` (same order, same count).
    """

    model = FieldModel.DISTORTED

    def __init__(self, moment_a_m2: float, alphas_m3: tuple[float, ...]) -> None:
        self.moment_a_m2 = positive_scalar("moment_a_m2", moment_a_m2)
        alphas = tuple(float(a) for a in alphas_m3)
        if not all(math.isfinite(a) and a >= 0.0 for a in alphas):
            raise OutOfRangeError("alphas_m3", alphas_m3, "finite susceptibility-volumes ≥ 0 [m³]")
        self.alphas_m3 = alphas
        self._cache_state: MagnetState | None = None
        self._cache_sources: tuple[tuple[float, ...], ...] = ()
        self._cache_array_of: tuple[tuple[float, ...], ...] | None = None
        self._cache_array = np.zeros((0, 6))

    def sources(self, state: MagnetState) -> tuple[tuple[float, ...], ...]:
        """``((x, y, z, mx, my, mz), ...)``: the actuator dipole first, then the induced ones.

        Cached for the last ``state`` (by identity): the arm moves slower than the plant steps.
        """
        if state is self._cache_state:
            return self._cache_sources
        if len(state._wrist) != len(self.alphas_m3):
            raise ShapeError(
                "state.wrist_points_m",
                state.wrist_points_m,
                f"{len(self.alphas_m3)} wrist points (one per α of [distortion])",
            )
        ax, ay, az = state._pa
        k = self.moment_a_m2
        mx, my, mz = (k * c for c in state._ma)
        out = [(ax, ay, az, mx, my, mz)]
        for (wx, wy, wz), alpha in zip(state._wrist, self.alphas_m3, strict=True):
            hx, hy, hz = dipole_h(wx - ax, wy - ay, wz - az, mx, my, mz)
            out.append((wx, wy, wz, alpha * hx, alpha * hy, alpha * hz))
        self._cache_state, self._cache_sources = state, tuple(out)
        return self._cache_sources

    def induced_moments_a_m2(self, state: MagnetState) -> np.ndarray:
        """The induced moments m_i [A·m²], shape (k, 3)."""
        return np.array([s[3:] for s in self.sources(state)[1:]]).reshape(-1, 3)

    def field(self, state: MagnetState, points_m: np.ndarray) -> np.ndarray:
        pts = vector3("points_m", points_m)
        total = np.zeros(np.broadcast_shapes(pts.shape, (3,)))
        for src in self.sources(state):
            total += dipole_field(pts - np.asarray(src[:3]), np.asarray(src[3:]))
        return total

    def force_torque(
        self, state: MagnetState, capsule_position_m: np.ndarray, capsule_moment_a_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        pc = vector3("capsule_position_m", capsule_position_m)
        mc = vector3("capsule_moment_a_m2", capsule_moment_a_m2)
        shape = np.broadcast_shapes(pc.shape, mc.shape)
        f, h = np.zeros(shape), np.zeros(shape)
        for src in self.sources(state):
            p = pc - np.asarray(src[:3])
            m = np.asarray(src[3:])
            f += magnetic_force(p, m, mc)
            h += dipole_field(p, m)
        return f, MU0 * np.cross(mc, h)

    def source_array(self, state: MagnetState) -> np.ndarray:
        """:meth:`sources` as the (k, 6) array of :mod:`sim.plant.capsule_kernel` (cached
        likewise)."""
        sources = self.sources(state)
        if self._cache_array_of is not sources:
            self._cache_array_of, self._cache_array = sources, np.array(sources)
        return self._cache_array

    def force_torque_fast(self, state, px, py, pz, mx, my, mz):
        return _sources_wrench(self.source_array(state), px, py, pz, mx, my, mz)


def make_field(model: FieldModel | str, params: Params) -> TruthField:
    """The truth field ``model`` (an enum member or its value, e.g. ``"cylinder"``)."""
    from sim.plant.field_cylinder import CylinderField  # magpylib import only when asked for

    try:
        kind = FieldModel(model)
    except ValueError as exc:
        raise InvalidInputError("model", model, f"one of {[m.value for m in FieldModel]}") from exc
    act = params.actuator
    if kind is FieldModel.DIPOLE:
        return DipoleField(act.dipole_moment_a_m2)
    if kind is FieldModel.CYLINDER:
        return CylinderField(act.dipole_moment_a_m2, act.diameter_m, act.height_m)
    return DistortedField(
        act.dipole_moment_a_m2, tuple(alpha for _, _, alpha in params.distortion.points())
    )
