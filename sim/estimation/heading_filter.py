"""Extended Kalman filter for the capsule's heading and its rate, from a 5-DOF localizer.

The filter predicts with the plant's torque model (eq. 5): the capsule's magnet, of moment
‖m_c‖ along the heading u, feels τ = μ0 m_c × H and turns toward the field against the water's
drag. For the heading alone (roll about the capsule's axis does not move it) the rigid body's
J ω̇ = τ − c ω, with ω ⊥ u and ``v = ω × u`` the heading's velocity on the unit sphere, reads

    u̇ = v,    v̇ = k P_u (H + ‖H‖ b) − β v − ‖v‖² u,

k = μ0 ‖m_c‖ / J [1/(s²·A/m)] (J the transverse inertia with the water's added inertia),
P_u = I − u uᵀ, β = c / J [1/s] (Stokes drag with the plant's boundary-layer factor at the
rocking frequency √(k ‖H‖), plus the quadratic term; :class:`HeadingModel`), and the term
−‖v‖² u that keeps u on the sphere. H is the *modelled* field at the estimated position (the
point dipole at the arm's current magnet pose, the controller's own model), supplied by the
caller. b is a tangent vector at u, the **field offset** [rad]: the truth field the capsule
aligns with is the modelled one turned by b (soft iron in the wrist, a finite magnet, a
constant disturbing torque τ_b shows as b ≈ τ_b × u / (μ0 ‖m_c‖ ‖H‖)). It is estimated as a
random walk: without it the model would pull the estimate toward the modelled field direction
between measurements, a bias of the very mismatch the heading loop is there to correct.

State and error state. The nominal state is (u, v, b) with v and b tangent at u. The error state
is (δθ, δv, δb), each a tangent 2-vector (δθ the small rotation of u). The linearized dynamics
act on both tangent axes alike (the stiffness about the aligned pose, κ = k H·u, and the drag are
isotropic), and so do the measurement noise (σ per tangent axis) and the process noise: the 6×6
covariance is exactly P₃ ⊗ I₂ for a 3×3 P₃ over (θ, v, b), which is what the filter keeps.
Moving the tangent basis along with u (parallel transport) leaves an isotropic covariance as it
is.

Prediction over a sub-step h (≤ ``max_step_s``): drag implicit, ``v⁺ = (v + h a) / (1 + h β)``
with a = k P_u(H + ‖H‖ b), then u⁺ = exp_u(h v⁺) (the great circle), v⁺ and b transported to u⁺.
Its Jacobian, with d = 1/(1 + h β) and ω² = k ‖H‖:

    F = [[1 − h² κ d, h d, h² ω² d],
         [−h κ d,     d,   h ω² d  ],
         [0,          0,   1       ]],

plus white angular-acceleration noise of density ``accel_psd_rad2_s3`` on v (its exact
discretization for the double integrator) and a random walk of density ``offset_psd_rad2_s``
on b.

Update with a measured heading z (σ per tangent axis): the innovation is y = log_u(z), the
tangent vector at u whose length is the angle from u to z; it is gated on ‖y‖² / S (χ², 2 DOF),
and the Kalman gain K = P₃[:, 0] / S (S = P₃[0, 0] + σ²) moves v and b by K₁ y, K₂ y and turns
u by K₀ y (Joseph form for P₃).

Latency, as in :mod:`sim.estimation.ekf`: each prediction step is kept for ``history_s`` with its
inputs (length, field); a measurement stamped in the past is fused at the stored step nearest
its time (moved there along the estimated rate) and the later steps are predicted again from the
corrected state with their stored inputs, re-applying their measurements. A measurement older
than the history is fused now, moved along the estimated rate, with the rate's uncertainty over
its age added to its noise.

Frames and units: world frame (the arm's base, z up); headings are unit vectors; angles [rad],
rates [rad/s], fields [A/m], times [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.errors import NonFiniteError, OutOfRangeError, ShapeError
from sim.estimation.delayed import TIME_TOLERANCE_S, history_index, measurement_age_s
from sim.magnetics.dipole import MU0
from sim.plant.body_model import CapsuleBody
from sim.validation import positive_scalar, scalar_in_range, unit_vector3, vector3

#: χ² quantile for 2 DOF at 99.9 %: a true measurement is rejected once in a thousand.
CHI2_2DOF_999 = 13.816


@dataclass(frozen=True, slots=True)
class HeadingModel:
    """The plant's rotational constants as the filter uses them (transverse axis, SI).

    Attributes:
        stiffness_per_field: k = μ0 ‖m_c‖ / J [1/(s²·A/m)]: angular acceleration per radian of
            misalignment per A/m of field.
        drag_linear_s: Stokes rotational drag over the inertia, c_lin / J [1/s].
        boundary_layer_gain_s05: G of the plant's oscillatory boundary layer: the linear drag is
            multiplied by 1 + G √ω_n at the rocking frequency ω_n = √(k ‖H‖) [s^½].
        drag_quadratic: Quadratic rotational drag over the inertia, c_quad / J [1/rad].
    """

    stiffness_per_field: float
    drag_linear_s: float
    boundary_layer_gain_s05: float
    drag_quadratic: float

    @classmethod
    def from_body(cls, body: CapsuleBody) -> HeadingModel:
        """The constants of :func:`sim.plant.body_model.capsule_body`'s capsule."""
        j = body.inertia_transverse_kg_m2
        return cls(
            stiffness_per_field=MU0 * body.moment_a_m2 / j,
            drag_linear_s=body.rot_drag_linear_transverse / j,
            boundary_layer_gain_s05=body.rot_boundary_layer_gain_s05,
            drag_quadratic=body.rot_drag_quadratic_transverse / j,
        )

    def drag_s(self, field_norm_a_m: float, rate_rad_s: float) -> float:
        """β [1/s] at a field of ‖H‖ [A/m] and a heading rate of ‖v‖ [rad/s]."""
        omega2 = self.stiffness_per_field * field_norm_a_m
        return self.drag_linear_s * (
            1.0 + self.boundary_layer_gain_s05 * math.sqrt(math.sqrt(omega2))
        ) + (self.drag_quadratic * rate_rad_s)


@dataclass(frozen=True, slots=True)
class HeadingFilterConfig:
    """Tuning of :class:`HeadingFilter`, checked on construction.

    Attributes:
        accel_psd_rad2_s3: Density of the white angular acceleration the model misses (fluid
            torques of a moving capsule, contacts) [rad²/s³].
        offset_psd_rad2_s: Density of the field offset's random walk [rad²/s]: how fast the
            mismatch between the modelled and the true field direction may change as the
            magnet moves.
        gate_chi2: Innovation gate on the squared Mahalanobis distance (2 DOF); ``math.inf``
            disables it.
        reinit_after_rejections: After this many consecutive rejections the heading re-centres
            on the latest measurement (rate zeroed, offset kept); 0 never re-centres.
        history_s: How far back [s] delayed measurements are fused exactly.
        max_step_s: Longest single prediction sub-step [s] (the rocking at ω_n ≤ 80 rad/s
            needs ω_n h well below 2).
        initial_heading_std_rad, initial_rate_std_rad_s, initial_offset_std_rad: σ of the
            state after a reset [rad, rad/s, rad].
    """

    accel_psd_rad2_s3: float = 1.0
    offset_psd_rad2_s: float = 1e-3
    gate_chi2: float = CHI2_2DOF_999
    reinit_after_rejections: int = 5
    history_s: float = 0.25
    max_step_s: float = 0.005
    initial_heading_std_rad: float = math.radians(5.0)
    initial_rate_std_rad_s: float = 0.5
    initial_offset_std_rad: float = math.radians(10.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, hi in (("accel_psd_rad2_s3", 1e6), ("offset_psd_rad2_s", 1e3)):
            set_(self, name, scalar_in_range(name, getattr(self, name), 0.0, hi))
        gate = self.gate_chi2
        if not (isinstance(gate, int | float) and gate == math.inf):
            gate = positive_scalar("gate_chi2", gate)
        set_(self, "gate_chi2", float(gate))
        n = self.reinit_after_rejections
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise OutOfRangeError("reinit_after_rejections", n, "an integer ≥ 0")
        set_(self, "history_s", scalar_in_range("history_s", self.history_s, 0.0, 10.0))
        set_(self, "max_step_s", scalar_in_range("max_step_s", self.max_step_s, 1e-6, 0.1))
        for name in ("initial_heading_std_rad", "initial_rate_std_rad_s", "initial_offset_std_rad"):
            set_(self, name, positive_scalar(name, getattr(self, name)))


@dataclass(frozen=True, slots=True, eq=False)
class HeadingUpdate:
    """Outcome of one :meth:`HeadingFilter.update`.

    Attributes:
        accepted: The measurement passed the gate and was fused.
        reinitialized: Rejections ran past ``reinit_after_rejections`` and the heading was
            re-centred on this measurement.
        mahalanobis_sq: ‖y‖² / S (χ², 2 DOF).
        innovation_rad: The angle from the predicted heading to the measured one [rad].
        age_s: Filter time minus the measurement's time [s].
        replayed_steps: Prediction steps run again after a delayed fusion.
    """

    accepted: bool
    reinitialized: bool
    mahalanobis_sq: float
    innovation_rad: float
    age_s: float
    replayed_steps: int


# -- geometry on the unit sphere (3-vectors as numpy arrays; cheap at this size) ----------------


def _tangent(u: np.ndarray, x: np.ndarray) -> np.ndarray:
    return x - float(x @ u) * u


def _log(u: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Tangent vector at u toward z whose length is the angle between them."""
    c = float(u @ z)
    t = z - c * u
    s = math.sqrt(float(t @ t))
    if s < 1e-15:
        return np.zeros(3)  # equal (or exactly opposite: no preferred direction)
    return t * (math.atan2(s, c) / s)


def _exp_transport(u: np.ndarray, d: np.ndarray, *carried: np.ndarray) -> tuple[np.ndarray, ...]:
    """u moved along the great circle by the tangent d, and ``carried`` transported with it.

    The rotation about u × d / ‖d‖ by ‖d‖ takes u to exp_u(d) and maps tangent vectors at u to
    tangent vectors there (parallel transport along the geodesic).
    """
    angle = math.sqrt(float(d @ d))
    if angle < 1e-15:
        return (u, *carried)
    n = np.cross(u, d) / angle
    c, s = math.cos(angle), math.sin(angle)
    out = [c * u + (s / angle) * d]
    for x in carried:
        out.append(c * x + s * np.cross(n, x) + (1.0 - c) * float(n @ x) * n)
    u_new = out[0] / math.sqrt(float(out[0] @ out[0]))
    return (u_new, *(_tangent(u_new, x) for x in out[1:]))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class _Step:
    """One stored step: its inputs (to predict it again) and its posterior."""

    __slots__ = ("t", "h", "field", "u", "v", "b", "P", "meas")

    def __init__(self, t, h, field, u, v, b, P) -> None:
        self.t = t
        self.h = h  # length of the prediction that led here [s] (0: a reset)
        self.field = field  # modelled H over that prediction [A/m]
        self.u, self.v, self.b, self.P = u, v, b, P  # posterior at t
        self.meas: list[tuple[np.ndarray, float]] = []  # (z, σ² [rad²]) fused at t


class HeadingFilter:
    """EKF for the capsule's heading, its rate and the field offset (module docstring).

    Args:
        heading: Initial heading, unit 3-vector (e.g. the modelled field direction, eq. 7).
        model: The rotational constants (:meth:`HeadingModel.from_body`).
        t_s: Filter time [s] of the initial estimate.
        config: Tuning (default :class:`HeadingFilterConfig`).

    Typical loop::

        hf.predict_to(t_s, field_a_m)           # the modelled H at the estimated position
        hf.update(m.heading, m.heading_noise_std_rad, m.t_measured_s)
    """

    def __init__(
        self,
        heading: object,
        model: HeadingModel,
        *,
        t_s: float = 0.0,
        config: HeadingFilterConfig | None = None,
    ) -> None:
        if not isinstance(model, HeadingModel):
            raise OutOfRangeError("model", model, "a HeadingModel")
        if config is None:
            config = HeadingFilterConfig()
        elif not isinstance(config, HeadingFilterConfig):
            raise OutOfRangeError("config", config, "a HeadingFilterConfig")
        self._model = model
        self._config = config
        self._t = 0.0
        self.accepted_count = 0
        self.rejected_count = 0
        self.reinit_count = 0
        self.stale_count = 0
        self.reset(heading, t_s=t_s)

    # -- state --------------------------------------------------------------------------------

    @property
    def config(self) -> HeadingFilterConfig:
        return self._config

    @property
    def model(self) -> HeadingModel:
        return self._model

    @property
    def t_s(self) -> float:
        """Filter time [s]: the time the current estimate refers to."""
        return self._t

    @property
    def heading(self) -> np.ndarray:
        """Estimated heading, world frame, unit vector (3,), read-only."""
        return self._u

    @property
    def heading_rate_rad_s(self) -> np.ndarray:
        """Estimated du/dt, tangent at the heading [rad/s], (3,), read-only."""
        return self._v

    @property
    def angular_velocity_rad_s(self) -> np.ndarray:
        """The transverse angular velocity ω = u × v that turns the heading [rad/s], (3,)."""
        return np.cross(self._u, self._v)

    @property
    def field_offset_rad(self) -> np.ndarray:
        """Estimated field offset b, tangent at the heading [rad], (3,), read-only: the capsule
        settles at the modelled field direction turned by b."""
        return self._b

    @property
    def covariance(self) -> np.ndarray:
        """P₃ over (θ, v, b) [rad², rad²/s, rad²/s², ...], the same for both tangent axes."""
        return self._P

    @property
    def heading_std_rad(self) -> float:
        """σ of the heading estimate per tangent axis [rad]."""
        return math.sqrt(float(self._P[0, 0]))

    @property
    def time_since_update_s(self) -> float:
        """Filter time minus the measurement time of the newest fused measurement [s]."""
        return self._t - self._t_info

    def reset(
        self,
        heading: object,
        *,
        t_s: float | None = None,
        field_offset_rad: object | None = None,
    ) -> None:
        """Restart at ``heading`` at rest, with the configured initial σ; clears the history.

        Args:
            heading: Unit 3-vector.
            t_s: New filter time [s]; default keeps the current one.
            field_offset_rad: Initial offset (projected onto the tangent plane); default zero.
        """
        u = self._unit("heading", heading)
        if t_s is not None:
            t = float(t_s)
            if not math.isfinite(t):
                raise NonFiniteError("t_s", t_s, "a finite time [s]")
            self._t = t
        b = np.zeros(3)
        if field_offset_rad is not None:
            b = _tangent(u, self._vec3("field_offset_rad", field_offset_rad))
        cfg = self._config
        P = np.diag(
            [
                cfg.initial_heading_std_rad**2,
                cfg.initial_rate_std_rad_s**2,
                cfg.initial_offset_std_rad**2,
            ]
        )
        self._start(u, np.zeros(3), b, P)

    def _start(self, u: np.ndarray, v: np.ndarray, b: np.ndarray, P: np.ndarray) -> None:
        self._u, self._v, self._b, self._P = _frozen(u), _frozen(v), _frozen(b), _frozen(P)
        self._history = [_Step(self._t, 0.0, None, self._u, self._v, self._b, self._P)]
        self._t_info = self._t
        self._run_rejected = 0

    @staticmethod
    def _vec3(name: str, value: object) -> np.ndarray:
        arr = vector3(name, value)
        if arr.shape != (3,):
            raise ShapeError(name, value, "an array of shape (3,)")
        return np.array(arr, dtype=float)

    @classmethod
    def _unit(cls, name: str, value: object) -> np.ndarray:
        arr = unit_vector3(name, value)
        if arr.shape != (3,):
            raise ShapeError(name, value, "a unit vector of shape (3,)")
        return np.array(arr, dtype=float) / math.sqrt(float(arr @ arr))

    # -- prediction ---------------------------------------------------------------------------

    def predict_to(self, t_s: float, field_a_m: object) -> None:
        """Advance the estimate to ``t_s`` [s] (≥ :attr:`t_s`) under the modelled field.

        Args:
            t_s: Absolute time [s].
            field_a_m: The modelled H at the capsule [A/m], world frame (3,), held over the
                interval (callers refresh it at least once per measurement).
        """
        t = float(t_s)
        if not math.isfinite(t):
            raise NonFiniteError("t_s", t_s, "a finite time [s]")
        dt = t - self._t
        if dt < -TIME_TOLERANCE_S:
            raise OutOfRangeError("t_s", t_s, f"a time ≥ the filter time {self._t!r} s")
        if dt <= 0.0:
            return
        field = _frozen(self._vec3("field_a_m", field_a_m))
        n = math.ceil(dt / self._config.max_step_s - 1e-9)
        h = dt / n
        t0 = self._t
        for i in range(1, n + 1):
            u, v, b, P = self._predict(self._u, self._v, self._b, self._P, h, field)
            self._u, self._v, self._b, self._P = u, v, b, P
            self._t = t0 + dt * i / n
            self._remember(_Step(self._t, h, field, u, v, b, P))

    def _predict(self, u, v, b, P, h: float, field: np.ndarray):
        model, cfg = self._model, self._config
        k = model.stiffness_per_field
        field_norm = math.sqrt(float(field @ field))
        omega2 = k * field_norm
        beta = model.drag_s(field_norm, math.sqrt(float(v @ v)))
        kappa = k * float(field @ u)
        a = k * _tangent(u, field) + omega2 * b
        d = 1.0 / (1.0 + h * beta)
        v1 = _tangent(u, (v + h * a) * d)
        u_new, v_new, b_new = _exp_transport(u, h * v1, v1, b)
        F = np.array(
            [
                [1.0 - h * h * kappa * d, h * d, h * h * omega2 * d],
                [-h * kappa * d, d, h * omega2 * d],
                [0.0, 0.0, 1.0],
            ]
        )
        # White acceleration on v (exact for the double integrator over h); the offset's random
        # walk enters the rate only through F, so its own term suffices.
        qa, qb = cfg.accel_psd_rad2_s3, cfg.offset_psd_rad2_s
        Q = np.array(
            [
                [qa * h * h * h / 3.0, qa * h * h / 2.0, 0.0],
                [qa * h * h / 2.0, qa * h, 0.0],
                [0.0, 0.0, qb * h],
            ]
        )
        P_new = F @ P @ F.T + Q
        P_new = 0.5 * (P_new + P_new.T)
        total = float(u_new.sum() + v_new.sum() + b_new.sum() + P_new.sum())
        if not math.isfinite(total):
            raise NonFiniteError("field_a_m", field, "a field that keeps the estimate finite")
        return _frozen(u_new), _frozen(v_new), _frozen(b_new), _frozen(P_new)

    def _remember(self, step: _Step) -> None:
        hist = self._history
        hist.append(step)
        horizon = self._t - self._config.history_s
        k = 0
        while k + 1 < len(hist) and hist[k + 1].t <= horizon:
            k += 1
        if k:
            del hist[:k]

    # -- update -------------------------------------------------------------------------------

    def update(
        self,
        z: object,
        noise_std_rad: float = math.radians(1.0),
        t_measured_s: float | None = None,
    ) -> HeadingUpdate:
        """Fuse a measured heading.

        Args:
            z: Measured heading, world frame, unit vector (3,).
            noise_std_rad: Its σ per tangent axis [rad], > 0.
            t_measured_s: When the capsule pointed along ``z`` [s]; ``None`` means now. Must not
                be later than the filter time (predict up to it first).

        Returns:
            What happened (accepted, distance, innovation angle, age, steps predicted again).

        Raises:
            ShapeError, NonFiniteError, NotUnitVectorError: ``z`` is not a unit 3-vector.
            OutOfRangeError: ``noise_std_rad`` ≤ 0, or ``t_measured_s`` is in the future.
        """
        zv = self._unit("z", z)
        sigma = positive_scalar("noise_std_rad", noise_std_rad)
        r = sigma * sigma
        t_now = self._t
        age = measurement_age_s(t_measured_s, t_now)
        hist = self._history
        j = history_index(hist, t_now, age)
        if j is None:
            # Older than the history: use it now, moved along the rate, its noise grown by
            # the rate's uncertainty over its age.
            self.stale_count += 1
            j = len(hist) - 1
            zv = _exp_transport(zv, _tangent(zv, self._v * age))[0]
            r = r + float(self._P[1, 1]) * age * age
        elif age > TIME_TOLERANCE_S:
            shift = hist[j].t - (t_now - age)  # at most half a step, either sign
            if shift != 0.0:
                zv = _exp_transport(zv, _tangent(zv, hist[j].v * shift))[0]
        return self._fuse(j, zv, r, age)

    def _fuse(self, j: int, z: np.ndarray, r: float, age: float) -> HeadingUpdate:
        step = self._history[j]
        fused = _kalman(step.u, step.v, step.b, step.P, z, r, self._config.gate_chi2)
        d2, y_angle = fused[4], fused[5]
        if fused[0] is None:
            self.rejected_count += 1
            self._run_rejected += 1
            n = self._config.reinit_after_rejections
            if n and self._run_rejected >= n:
                self._reinitialize(z, r, age)
                return HeadingUpdate(False, True, d2, y_angle, age, 0)
            return HeadingUpdate(False, False, d2, y_angle, age, 0)
        self.accepted_count += 1
        self._run_rejected = 0
        self._t_info = max(self._t_info, self._t - age)
        step.meas.append((z, r))
        step.u, step.v, step.b, step.P = fused[:4]
        replayed = self._replay(j)
        return HeadingUpdate(True, False, d2, y_angle, age, replayed)

    def _replay(self, j: int) -> int:
        """Predict the steps after ``j`` again from its corrected posterior; return their count."""
        hist = self._history
        prev = hist[j]
        u, v, b, P = prev.u, prev.v, prev.b, prev.P
        for k in range(j + 1, len(hist)):
            step = hist[k]
            u, v, b, P = self._predict(u, v, b, P, step.h, step.field)
            for z, r in step.meas:
                # Re-fused without the gate: each passed it when it was first applied.
                u, v, b, P = _kalman(u, v, b, P, z, r, math.inf)[:4]
            step.u, step.v, step.b, step.P = u, v, b, P
        last = hist[-1]
        self._u, self._v, self._b, self._P = last.u, last.v, last.b, last.P
        return len(hist) - 1 - j

    def _reinitialize(self, z: np.ndarray, r: float, age: float) -> None:
        """Re-centre the heading on ``z`` at rest (keep the offset and its variance)."""
        self.reinit_count += 1
        b = _tangent(z, self._b)
        P = np.diag([r, self._config.initial_rate_std_rad_s**2, float(self._P[2, 2])])
        self._start(z, np.zeros(3), b, P)
        self._t_info = self._t - age


def _kalman(u, v, b, P, z, r: float, gate: float):
    """Heading update: ``(u⁺, v⁺, b⁺, P⁺, d², angle)``, or ``(None, ..., d², angle)`` if gated."""
    y = _log(u, z)
    angle = math.sqrt(float(y @ y))
    s = float(P[0, 0]) + r
    d2 = angle * angle / s
    if not d2 <= gate:
        return None, None, None, None, d2, angle
    K = P[:, 0] / s
    v1 = v + K[1] * y
    b1 = b + K[2] * y
    u_new, v_new, b_new = _exp_transport(u, K[0] * y, v1, b1)
    A = np.eye(3)
    A[:, 0] -= K
    P_new = A @ P @ A.T + r * np.outer(K, K)
    P_new = 0.5 * (P_new + P_new.T)
    return _frozen(u_new), _frozen(v_new), _frozen(b_new), _frozen(P_new), d2, angle
