"""The simulated plant: the capsule as a rigid body in water (the tank or the stomach), driven by
a truth field.

Frames and state. World frame = the arm's base, z up. The capsule's body frame has its principal
axis — the direction of its magnet's moment, its "heading" — along body **+z**; the orientation
quaternion (w, x, y, z) maps body to world. Velocities are world-frame; the angular velocity in
:class:`CapsuleState` too (body-frame internally). The full rotation is integrated, roll (about
body z) included: the magnetic torque μ0 m × H has no component along m, so roll is driven only
by the Kirchhoff coupling terms and damped by the axial rotational drag; it starts at the
shortest-arc rotation of :func:`heading_quaternion` and is what turns the camera's image.

Forces (constants and their sources in :mod:`sim.plant.body_model`):

* magnetic force and torque from the truth field (:mod:`sim.plant.fields`) on the capsule's *actual*
  moment ‖m_c‖ × its principal axis — not the aligned assumption of the controller;
* apparent weight (weight − buoyancy) at the centre, no torque (centre of mass = centre of
  buoyancy);
* drag, linear + quadratic per body axis, and added mass, with Kirchhoff's equations for a body in
  an ideal fluid (Lamb §124): P = M v, L = J ω in the body frame,
  dP/dt + ω × P = F, dL/dt + ω × L + v × P = τ (the v × P term is the Munk moment);
* contacts with the walls of the scene (:mod:`sim.plant.walls`: the tank's floor, walls and
  lid, or the stomach's mucosa), one path for all, through the walls' signed distance grid: the
  capsule's contact shape is its real one, the sphere-swept segment of its length and diameter
  (radius b = D/2 around a segment of half-length L/2 − b), tested at
  :data:`~sim.plant.capsule_kernel.SEGMENT_SAMPLES` points along the segment; inelastic normal
  response and Coulomb friction (coefficient per scene, ``[plant] friction_*``). Contacts are
  solved at the velocity level (sequential impulses with speculative contacts and Baumgarte
  correction, including the angular response), then a position guard moves the capsule back
  along the wall's normal should anything remain: the capsule never leaves its walls.

Integration: semi-implicit (symplectic) Euler at ``dt_s`` (default 1 kHz): forces at the start of
the step, velocities updated with the drag treated implicitly (lagged quadratic coefficient), then
positions and orientation (exponential map) with the new velocities. The magnetic alignment is
the stiff part (‖p‖ = 0.12 m: ω_n ≈ 80 rad/s); the scheme is stable for ω_n·dt < 2 and each step is
split into substeps so that ω_n·dt_sub ≤ 0.3, ω_n² estimated from the last field seen
(μ0 ‖m_c‖ ‖H‖ / J for the alignment, 4 ‖f_m‖ / (‖p‖ M) for the translation).

The step itself is compiled (:mod:`sim.plant.capsule_kernel`): with the DIPOLE and DISTORTED fields
(sums of point dipoles) a call of :meth:`CapsulePlant.step` runs all its steps in the kernel;
with CYLINDER (magpylib) each substep goes back to Python for the field, far slower (the bench's
``sim_realtime_factor`` and ``sim_realtime_factor_cylinder`` compare the two).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.errors import InvalidInputError, OutOfRangeError, ZeroVectorError
from sim.magnetics.dipole import MU0
from sim.params import Params
from sim.plant.body_model import CapsuleBody, capsule_body
from sim.plant.capsule_kernel import (
    SEGMENT_SAMPLES,
    advance,
    body_vector,
    substep,
    substep_count,
)
from sim.plant.fields import DipoleField, MagnetState, TruthField
from sim.plant.walls import Walls, tank_walls
from sim.validation import positive_scalar, unit_vector3, vector3

#: Slowest allowed plant rate is 1 kHz.
MAX_DT_S = 1e-3
#: Tolerance [m] of the containment guarantee.
CONTAINMENT_TOL_M = 1e-9
_NO_SOURCES = np.zeros((0, 6))


def _rotate(qw, qx, qy, qz, x, y, z) -> tuple[float, float, float]:
    """R(q) · (x, y, z) for a unit quaternion (w, x, y, z), world from body."""
    tx = 2.0 * (qy * z - qz * y)
    ty = 2.0 * (qz * x - qx * z)
    tz = 2.0 * (qx * y - qy * x)
    return (
        x + qw * tx + qy * tz - qz * ty,
        y + qw * ty + qz * tx - qx * tz,
        z + qw * tz + qx * ty - qy * tx,
    )


def _rotate_inv(qw, qx, qy, qz, x, y, z) -> tuple[float, float, float]:
    """R(q)ᵀ · (x, y, z)."""
    return _rotate(qw, -qx, -qy, -qz, x, y, z)


@dataclass(frozen=True)
class CapsuleState:
    """The capsule's rigid-body state (world frame, SI).

    Attributes:
        t_s: Plant time [s].
        position_m: Centre p_c [m].
        velocity_m_s: Velocity of the centre [m/s].
        orientation_wxyz: Unit quaternion, world from body (body +z = principal axis).
        angular_velocity_rad_s: Angular velocity [rad/s], world frame.
    """

    t_s: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    orientation_wxyz: np.ndarray
    angular_velocity_rad_s: np.ndarray

    @property
    def heading(self) -> np.ndarray:
        """Unit principal axis in the world frame (the direction of the capsule's moment)."""
        w, x, y, z = self.orientation_wxyz
        return np.array([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)])


@dataclass(frozen=True)
class Wrench:
    """Force [N] or torque [N·m] parts acting on the capsule in the last substep (world frame).

    ``apparent_weight`` is zero for torques (it acts at the centre).
    """

    magnetic: np.ndarray
    apparent_weight: np.ndarray
    drag: np.ndarray
    contact: np.ndarray
    external: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.magnetic + self.apparent_weight + self.drag + self.contact + self.external


def heading_quaternion(heading: np.ndarray) -> tuple[float, float, float, float]:
    """The shortest-arc rotation (w, x, y, z) taking body +z to the unit vector ``heading``."""
    h = unit_vector3("heading", heading)
    if h.shape != (3,):
        raise InvalidInputError("heading", heading, "a unit 3-vector")
    hx, hy, hz = (float(c) for c in h)
    if hz < -1.0 + 1e-12:
        return 0.0, 1.0, 0.0, 0.0  # half turn about x
    w, x, y = 1.0 + hz, -hy, hx
    n = math.sqrt(w * w + x * x + y * y)
    return w / n, x / n, y / n, 0.0


class CapsulePlant:
    """The capsule in its scene's walls (module docstring).

    Args:
        params: Parameter set (capsule, scene = the tank box, plant = water, drag, contacts).
        field: The truth field (default: the point dipole).
        dt_s: Integration step [s], at most 1 ms (default ``params.plant.dt_s``).
        walls: What the capsule can touch (default: the tank of ``params``).
    """

    def __init__(
        self,
        params: Params,
        field: TruthField | None = None,
        dt_s: float | None = None,
        walls: Walls | None = None,
    ) -> None:
        self.params = params
        self.body: CapsuleBody = capsule_body(params)
        self.field = DipoleField(params.actuator.dipole_moment_a_m2) if field is None else field
        dt = positive_scalar("dt_s", params.plant.dt_s if dt_s is None else dt_s)
        if dt > MAX_DT_S:
            raise OutOfRangeError("dt_s", dt, f"a step ≤ {MAX_DT_S} s (plant rate ≥ 1 kHz)")
        self.dt_s = dt
        self.walls = tank_walls(params) if walls is None else walls
        if not isinstance(self.walls, Walls):
            raise InvalidInputError("walls", walls, "a sim.plant.walls.Walls")
        b = self.body
        # The kernel's constant arrays (layout in sim.plant.capsule_kernel).
        self._body = body_vector(b)
        self._grid = np.ascontiguousarray(self.walls.grid.values_m, dtype=np.float64)
        self._wall = np.array(
            [
                *self.walls.grid.meta,
                float(params.plant.contact_slop_m),
                float(params.plant.contact_baumgarte),
                float(self.walls.friction),
            ]
        )
        if self._clearance_m(self.walls.rest_above_m, (1.0, 0.0, 0.0, 0.0)) < 0.0:
            raise OutOfRangeError("walls", self.walls.rest_above_m, "room for the capsule there")
        self._omega2 = 0.0
        self._torque_bias = np.zeros(3)
        self.reset()

    # -- state --------------------------------------------------------------------------------

    @property
    def field(self) -> TruthField:
        """The truth field model; may be swapped between steps."""
        return self._field

    @field.setter
    def field(self, value: TruthField) -> None:
        if not isinstance(value, TruthField):
            raise InvalidInputError("field", value, "a sim.fields.TruthField")
        self._field = value

    def reset(
        self,
        position_m: np.ndarray | None = None,
        heading: np.ndarray | None = None,
        velocity_m_s: np.ndarray | None = None,
        angular_velocity_rad_s: np.ndarray | None = None,
    ) -> CapsuleState:
        """Place the capsule; default: heading +x, resting on the first wall straight below the
        walls' ``rest_above_m`` (the tank's floor centre, or the stomach's wall below home).

        Raises :class:`OutOfRangeError` if the capsule (its swept sphere) would not be inside
        the walls.
        """
        q = heading_quaternion(np.array([1.0, 0.0, 0.0]) if heading is None else heading)
        if position_m is None:
            p = self._rest_below(self.walls.rest_above_m, q)
        else:
            arr = vector3("position_m", position_m)
            if arr.shape != (3,):
                raise InvalidInputError("position_m", position_m, "a 3-vector [m]")
            p = tuple(float(c) for c in arr)
            clearance = self._clearance_m(np.array(p), q)
            if clearance < -CONTAINMENT_TOL_M:
                raise OutOfRangeError(
                    "position_m",
                    position_m,
                    f"a capsule inside the walls (it would reach {-clearance * 1e3:.2f} mm in)",
                )
        v = self._vec_or_zero("velocity_m_s", velocity_m_s)
        w = self._vec_or_zero("angular_velocity_rad_s", angular_velocity_rad_s)
        qw, qx, qy, qz = q
        wb = _rotate_inv(qw, qx, qy, qz, *w)
        self._s = np.array([*p, *v, qw, qx, qy, qz, *wb])
        self._steps = 0
        self._omega2 = 0.0
        self._last = np.zeros(21)
        return self.state

    @property
    def state(self) -> CapsuleState:
        px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = self._s.tolist()
        return CapsuleState(
            self._steps * self.dt_s,
            np.array([px, py, pz]),
            np.array([vx, vy, vz]),
            np.array([qw, qx, qy, qz]),
            np.array(_rotate(qw, qx, qy, qz, wx, wy, wz)),
        )

    @property
    def position_m(self) -> np.ndarray:
        """The capsule's centre p_c [m] (what :attr:`state` holds, without building it)."""
        return self._s[:3].copy()

    @property
    def heading(self) -> np.ndarray:
        """The capsule's principal axis, world frame (what :attr:`state` holds, without building
        it)."""
        _, _, _, _, _, _, qw, qx, qy, qz = self._s[:10].tolist()
        return np.array(_rotate(qw, qx, qy, qz, 0.0, 0.0, 1.0))

    @property
    def torque_bias_nm(self) -> np.ndarray:
        """A constant external torque [N·m] about the centre, world frame, applied at every step
        (default zero): an unmodelled disturbance such as a tether's pull or an off-centre mass.
        Not cleared by :meth:`reset`."""
        return self._torque_bias.copy()

    @torque_bias_nm.setter
    def torque_bias_nm(self, value: object) -> None:
        arr = vector3("torque_bias_nm", value)
        if arr.shape != (3,):
            raise InvalidInputError("torque_bias_nm", value, "a 3-vector [N·m]")
        self._torque_bias = arr.astype(float)

    @property
    def last_force_n(self) -> Wrench:
        """Forces [N] of the last substep by origin (world frame), for the console's arrows."""
        fm, _, ext, drag, _, contact, _ = self._last.reshape(7, 3).copy()
        weight = np.array([0.0, 0.0, -self.body.apparent_weight_n])
        return Wrench(fm, weight, drag, contact, ext)

    @property
    def last_torque_nm(self) -> Wrench:
        """Torques [N·m] about the centre of the last substep by origin (world frame)."""
        _, tm, _, _, drag, _, contact = self._last.reshape(7, 3).copy()
        return Wrench(tm, np.zeros(3), drag, contact, np.zeros(3))

    def energy_j(self, magnet_state: MagnetState | None) -> float:
        """Mechanical energy [J]: kinetic (with the fluid's, via added mass) + magnetic
        (−μ0 m_c·H) + apparent-weight potential (height above z = 0)."""
        px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = self._s.tolist()
        b = self.body
        vbx, vby, vbz = _rotate_inv(qw, qx, qy, qz, vx, vy, vz)
        kinetic = 0.5 * (
            b.mass_transverse_kg * (vbx * vbx + vby * vby)
            + b.mass_axial_kg * vbz * vbz
            + b.inertia_transverse_kg_m2 * (wx * wx + wy * wy)
            + b.inertia_axial_kg_m2 * wz * wz
        )
        magnetic = 0.0
        if magnet_state is not None:
            ux, uy, uz = _rotate(qw, qx, qy, qz, 0.0, 0.0, 1.0)
            h = self._field.field(magnet_state, np.array([px, py, pz]))
            magnetic = -MU0 * b.moment_a_m2 * float(ux * h[0] + uy * h[1] + uz * h[2])
        return kinetic + magnetic + b.apparent_weight_n * pz

    # -- stepping -----------------------------------------------------------------------------

    def step(
        self,
        magnet_state: MagnetState | None,
        n_steps: int = 1,
        external_force_n: np.ndarray | None = None,
    ) -> None:
        """Advance ``n_steps`` steps of ``dt_s`` with the magnet held at ``magnet_state``.

        Returns nothing (read :attr:`state`: building it costs as much as a step).

        Args:
            magnet_state: The actuator (and wrist) pose; ``None`` = no magnet.
            n_steps: Number of steps (≥ 1).
            external_force_n: Extra world-frame force [N] at the centre (a push), held over the
                steps; for tests and the console. (:attr:`torque_bias_nm` adds a torque.)
        """
        if magnet_state is not None and not isinstance(magnet_state, MagnetState):
            raise InvalidInputError("magnet_state", magnet_state, "a MagnetState or None")
        if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
            raise OutOfRangeError("n_steps", n_steps, "an integer ≥ 1")
        ext = np.zeros(6)
        if external_force_n is not None:
            force = vector3("external_force_n", external_force_n)
            if force.shape != (3,):
                raise InvalidInputError("external_force_n", external_force_n, "a 3-vector [N]")
            ext[:3] = force
        ext[3:] = self._torque_bias
        n = int(n_steps)
        if magnet_state is None:
            sources = _NO_SOURCES
        else:
            source_array = getattr(self._field, "source_array", None)
            if source_array is None:  # a field that is not a sum of point dipoles (CYLINDER)
                self._step_python_field(magnet_state, n, ext)
                return
            sources = source_array(magnet_state)
        omega2 = advance(
            self._s,
            sources,
            ext,
            self._body,
            self._grid,
            self._wall,
            self.dt_s,
            n,
            self._omega2,
            self._last,
        )
        if omega2 < 0.0:  # the capsule sat on a dipole: impossible inside the walls
            raise ZeroVectorError("p", self._s[:3].copy(), "a capsule away from the magnets")
        self._omega2 = omega2
        self._steps += n

    def _step_python_field(self, magnet_state: MagnetState, n_steps: int, ext: np.ndarray) -> None:
        """:meth:`step` for a field evaluated in Python (its ``force_torque_fast``).

        Why a second loop beside the kernel's :func:`~sim.plant.capsule_kernel.advance`: a
        compiled loop cannot call a Python field (magpylib's cylinder) at each substep, so
        here the loop runs in Python around the same compiled substep (and substep count).
        ``tests/plant/test_capsule.py`` binds the two: a point-dipole field taken through this
        path follows the kernel's trajectory.
        """
        dt, s, mc = self.dt_s, self._s, self.body.moment_a_m2
        pa = np.asarray(magnet_state.position_m, dtype=float)
        for _ in range(n_steps):
            n_sub = substep_count(self._omega2, dt)
            h = dt / n_sub
            for _ in range(n_sub):
                px, py, pz, _, _, _, qw, qx, qy, qz = s[:10].tolist()
                ux, uy, uz = _rotate(qw, qx, qy, qz, 0.0, 0.0, 1.0)
                wrench = self._field.force_torque_fast(
                    magnet_state, px, py, pz, mc * ux, mc * uy, mc * uz
                )
                self._omega2 = substep(
                    s,
                    np.array(wrench),
                    True,
                    pa,
                    ext,
                    self._body,
                    self._grid,
                    self._wall,
                    h,
                    self._last,
                )
            self._steps += 1

    def _clearance_m(self, centre_m: np.ndarray, q: tuple[float, float, float, float]) -> float:
        """Smallest (distance to the wall − radius) [m] over the axis points the kernel tests."""
        u = np.array(_rotate(*q, 0.0, 0.0, 1.0))
        hl = self.body.segment_half_length_m
        z = hl * np.linspace(-1.0, 1.0, SEGMENT_SAMPLES)
        d = self.walls.grid.distance_m(np.asarray(centre_m, dtype=float) + z[:, None] * u)
        return float((-d).min()) - self.body.radius_m

    def _rest_below(
        self, start_m: np.ndarray, q: tuple[float, float, float, float]
    ) -> tuple[float, float, float]:
        """The centre straight below ``start_m`` where the capsule first touches a wall."""
        x, y, top = (float(c) for c in start_m)
        bottom = float(self.walls.grid.origin_m[2])
        if self._clearance_m(np.array([x, y, top]), q) < 0.0:
            raise OutOfRangeError("rest_above_m", start_m, "a point with room for the capsule")
        for _ in range(60):  # bisection to ≈ 1e-12 m: inside at `top`, touching below `bottom`
            mid = 0.5 * (top + bottom)
            if self._clearance_m(np.array([x, y, mid]), q) >= 0.0:
                top = mid
            else:
                bottom = mid
        return x, y, top

    @staticmethod
    def _vec_or_zero(name: str, value: np.ndarray | None) -> tuple[float, float, float]:
        if value is None:
            return 0.0, 0.0, 0.0
        arr = vector3(name, value)
        if arr.shape != (3,):
            raise InvalidInputError(name, value, "a 3-vector")
        return float(arr[0]), float(arr[1]), float(arr[2])
