"""The truth-field contract: which model (:class:`FieldModel`), where the magnet is
(:class:`MagnetState`) and what the plant asks of a field (:class:`TruthField`).

Its own module so that the models (:mod:`sim.plant.fields`, :mod:`sim.plant.field_cylinder`)
import the contract and not each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np

from sim.errors import NonFiniteError, NotUnitVectorError, ShapeError
from sim.validation import UNIT_TOLERANCE


class FieldModel(StrEnum):
    """Which truth field the plant feels (the controller always models a point dipole).

    The one definition: ``server.protocol`` carries it on the wire (config command, state).
    """

    DIPOLE = "dipole"
    """Point dipole: the controller's own model."""
    CYLINDER = "cylinder"
    """Finite axially magnetized cylinder (magpylib's closed form)."""
    DISTORTED = "distorted"
    """The cylinder plus the dipoles the magnet induces in the arm's wrist steel
    (:class:`sim.params.DistortionParams`)."""


@dataclass(frozen=True, eq=False)
class MagnetState:
    """Where the actuator magnet and the wrist's steel are, in the world frame.

    Attributes:
        position_m: Centre of the actuator magnet p_a [m], shape (3,).
        dipole: Unit dipole direction m̂_a, shape (3,).
        wrist_points_m: Centres of the induced dipoles of the DISTORTED model [m], shape (k, 3),
            in the order of :meth:`sim.params.DistortionParams.points` (k = 0 is fine for the
            models without steel; DISTORTED requires one point per α).

    Arrays are made read-only: field models cache per state object (by identity), so a state
    must not change after it is built.
    """

    position_m: np.ndarray
    dipole: np.ndarray
    wrist_points_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    _pa: tuple[float, float, float] = field(init=False, repr=False)
    _ma: tuple[float, float, float] = field(init=False, repr=False)
    _wrist: tuple[tuple[float, float, float], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Built once per arm update, so checked by hand on floats (the generic validators cost
        # ≈ 10 µs here); the errors are the same typed ones.
        p = _checked_array("position_m", self.position_m, (3,))
        m = _checked_array("dipole", self.dipole, (3,))
        pa, ma = tuple(p.tolist()), tuple(m.tolist())
        if abs(math.sqrt(ma[0] ** 2 + ma[1] ** 2 + ma[2] ** 2) - 1.0) > UNIT_TOLERANCE:
            raise NotUnitVectorError("dipole", self.dipole, f"unit length (±{UNIT_TOLERANCE:g})")
        w = _checked_array("wrist_points_m", self.wrist_points_m, (-1, 3))
        for arr in (p, m, w):
            arr.setflags(write=False)
        object.__setattr__(self, "position_m", p)
        object.__setattr__(self, "dipole", m)
        object.__setattr__(self, "wrist_points_m", w)
        object.__setattr__(self, "_pa", pa)
        object.__setattr__(self, "_ma", ma)
        object.__setattr__(self, "_wrist", tuple(tuple(row) for row in w.tolist()))

    @classmethod
    def between(cls, a: MagnetState, b: MagnetState, s: float) -> MagnetState:
        """The pose a fraction ``s`` ∈ [0, 1] of the way from ``a`` to ``b``: positions
        interpolated linearly, the dipole too and then renormalized.

        Built without re-checking (a convex combination of checked states is finite): the
        simulation interpolates the moving magnet several times a control tick.
        """
        if s >= 1.0:
            return b
        if s <= 0.0:
            return a
        m = [x + s * (y - x) for x, y in zip(a._ma, b._ma, strict=True)]
        norm = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
        if norm < 0.5 or len(a._wrist) != len(b._wrist):
            # Nearly opposite dipoles (a 180° flip within one tick), or different wrists:
            # no meaningful midpoint; take the nearer end.
            return a if s < 0.5 else b
        pa = tuple(x + s * (y - x) for x, y in zip(a._pa, b._pa, strict=True))
        ma = (m[0] / norm, m[1] / norm, m[2] / norm)
        wrist = tuple(
            tuple(x + s * (y - x) for x, y in zip(ra, rb, strict=True))
            for ra, rb in zip(a._wrist, b._wrist, strict=True)
        )
        state = object.__new__(cls)
        arrays = (np.array(pa), np.array(ma), np.array(wrist).reshape(-1, 3))
        for name, arr in zip(("position_m", "dipole", "wrist_points_m"), arrays, strict=True):
            arr.setflags(write=False)
            object.__setattr__(state, name, arr)
        object.__setattr__(state, "_pa", pa)
        object.__setattr__(state, "_ma", ma)
        object.__setattr__(state, "_wrist", wrist)
        return state


def _checked_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """A fresh finite float array of ``shape`` (−1: any count of rows), else a typed error."""
    try:
        arr = np.array(value, dtype=float)
        if shape[0] == -1:
            arr = arr.reshape(shape)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, value, f"a numeric array of shape {shape}") from exc
    if arr.shape != shape and shape[0] != -1:
        raise ShapeError(name, value, f"an array of shape {shape}")
    # A sum is NaN or ±inf as soon as one entry is (and ~20× cheaper than np.isfinite here).
    if not math.isfinite(sum(arr.ravel().tolist())):
        raise NonFiniteError(name, value, "finite numbers")
    return arr


@runtime_checkable
class TruthField(Protocol):
    """What the plant needs from a field model (all in the world frame, SI units)."""

    model: FieldModel

    def field(self, state: MagnetState, points_m: np.ndarray) -> np.ndarray:
        """H [A/m] at ``points_m`` [m] (shape (..., 3)), same shape out; for field lines."""
        ...

    def force_torque(
        self, state: MagnetState, capsule_position_m: np.ndarray, capsule_moment_a_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Force f [N] and torque τ [N·m] on a capsule dipole ``m_c`` [A·m²] at ``p_c`` [m].

        Position and moment may carry leading batch dimensions (broadcast); f = μ0 ∇(m_c·H),
        τ = μ0 m_c × H.
        """
        ...

    def force_torque_fast(
        self, state: MagnetState, px: float, py: float, pz: float, mx: float, my: float, mz: float
    ) -> tuple[float, float, float, float, float, float, float, float, float]:
        """One configuration on floats, no input checks: ``(fx, fy, fz, τx, τy, τz, Hx, Hy, Hz)``.

        The plant's hot path; H [A/m] at the capsule comes along for the plant's stiffness
        estimate and energy bookkeeping.
        """
        ...
