"""Extended Kalman filter for the capsule's position and velocity (the paper's sec. 3 estimator).

State ``x = [p (3), v (3)]``: capsule position [m] and velocity [m/s] in the world frame (the
arm's base frame, z up). The filter predicts with the *modelled* acceleration, supplied by the
caller as ``accel_fn(p, v) -> (a, da_dp, da_dv)`` (magnetic force, apparent weight and drag over
the mass, and their Jacobians): a constant-velocity filter lags the capsule and, in closed loop
with 0.5 mm noise at 30 Hz, let the controller go unstable (DESIGN.md, pitfalls).

Prediction (:meth:`CapsuleEKF.predict`) integrates the mean with semi-implicit Euler,
``v⁺ = v + h a(p, v)``, ``p⁺ = p + h v⁺`` (one model call per step, and stable for oscillatory
models up to ω·h < 2), and propagates the covariance with that map's exact Jacobian

    F = [[I + h² A_p, h I + h² A_v],
         [h A_p,      I + h A_v  ]],    A_p = ∂a/∂p, A_v = ∂a/∂v,

plus the white-acceleration process noise of spectral density ``q`` [m²/s³] per axis,
``Q = q [[h³/3 I, h²/2 I], [h²/2 I, h I]]``. Long steps are split into sub-steps of at most
``max_step_s``.

Updates (:meth:`CapsuleEKF.update`) take a position measurement with per-axis σ [m], gate it on
the squared Mahalanobis distance of the innovation (χ², 3 DOF), and apply the Kalman gain with the
Joseph form so the covariance stays symmetric positive definite.

Latency. Each prediction step is kept for ``history_s`` seconds: its time, prior and posterior
mean, posterior covariance, transition F, noise Q, and the measurements applied there. A
measurement stamped ``t_measured_s`` in the past is applied at the stored step nearest that time
(shifted by the estimated velocity across the remaining sub-step gap, at most half a step), and
the steps after it are re-propagated with their stored F and Q, re-applying their measurements.
Re-propagation uses the stored linearization (it does not call ``accel_fn`` again, whose closure
may depend on the actuator's pose at the time): it is exact for a linear model and first-order
accurate otherwise, which is ample for sub-millimetre corrections. A measurement older than the
history is applied now, shifted by ``v · age`` with the velocity uncertainty added to its noise
(counted in ``stale_count``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.errors import NonFiniteError, OutOfRangeError, ShapeError
from sim.estimation import ekf_kernel as kernel
from sim.estimation.delayed import TIME_TOLERANCE_S, history_index, measurement_age_s
from sim.validation import positive_scalar, scalar_in_range, vector3

#: χ² quantile for 3 DOF at 99.9 %: a true measurement is rejected once in a thousand.
CHI2_3DOF_999 = 16.266

AccelFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``accel_fn(p [m], v [m/s]) -> (a [m/s²] (3,), ∂a/∂p [1/s²] (3, 3), ∂a/∂v [1/s] (3, 3))``.

World frame. ``p`` and ``v`` are read-only views of the filter state: do not keep them.
"""

_I3 = np.eye(3)
_I6 = np.eye(6)
_ZERO3 = np.zeros(3)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, slots=True)
class EKFConfig:
    """Tuning of :class:`CapsuleEKF`, checked on construction.

    Attributes:
        accel_psd_m2_s3: Spectral density q of the white acceleration noise on each world axis
            [m²/s³] ((m/s²)² per Hz): what the model's acceleration misses. 1e-4 lets the
            velocity wander ≈ 1 mm/s in 10 ms.
        gate_chi2: Innovation gate on the squared Mahalanobis distance (3 DOF); measurements
            beyond it are rejected. ``math.inf`` disables the gate.
        reinit_after_rejections: After this many consecutive rejections the filter re-centres
            its position on the latest measurement (the capsule really moved, or the filter
            diverged); 0 never re-centres.
        history_s: How far back [s] delayed measurements are fused exactly (0: apply them now,
            shifted by the estimated velocity).
        max_step_s: Longest single integration sub-step [s].
    """

    accel_psd_m2_s3: float = 1e-4
    gate_chi2: float = CHI2_3DOF_999
    reinit_after_rejections: int = 5
    history_s: float = 0.25
    max_step_s: float = 0.01

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "accel_psd_m2_s3",
            scalar_in_range("accel_psd_m2_s3", self.accel_psd_m2_s3, 0.0, 1e6),
        )
        gate = self.gate_chi2
        if not (isinstance(gate, int | float) and gate == math.inf):
            gate = positive_scalar("gate_chi2", gate)
        set_(self, "gate_chi2", float(gate))
        n = self.reinit_after_rejections
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise OutOfRangeError("reinit_after_rejections", n, "an integer ≥ 0")
        set_(self, "history_s", scalar_in_range("history_s", self.history_s, 0.0, 10.0))
        set_(self, "max_step_s", scalar_in_range("max_step_s", self.max_step_s, 1e-6, 1.0))


@dataclass(frozen=True, slots=True, eq=False)
class UpdateResult:
    """Outcome of one :meth:`CapsuleEKF.update`.

    Attributes:
        accepted: The measurement passed the gate and was fused.
        reinitialized: Rejections ran past ``reinit_after_rejections`` and the position was
            re-centred on this measurement.
        mahalanobis_sq: Squared Mahalanobis distance of the innovation (χ², 3 DOF).
        innovation_m: Measurement minus predicted position at the measurement's time [m].
        age_s: Filter time minus the measurement's time [s] (0 for a current measurement).
        replayed_steps: Prediction steps re-propagated after a delayed fusion.
    """

    accepted: bool
    reinitialized: bool
    mahalanobis_sq: float
    innovation_m: np.ndarray
    age_s: float
    replayed_steps: int


class _Step:
    """One stored prediction step: enough to re-propagate after a delayed measurement."""

    __slots__ = ("t", "x_prior", "x", "P", "F", "Q", "meas")

    def __init__(self, t, x_prior, x, P, F, Q) -> None:
        self.t = t
        self.x_prior = x_prior  # mean after predicting to t, before the updates at t
        self.x = x  # posterior mean at t
        self.P = P  # posterior covariance at t
        self.F = F  # transition from the previous step's posterior (None for a reset)
        self.Q = Q
        self.meas: list[tuple[np.ndarray, np.ndarray]] = []  # (z [m], σ² [m²]) fused at t


def _kalman(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, r: np.ndarray, gate: float
) -> tuple[np.ndarray | None, np.ndarray | None, float, np.ndarray]:
    """Position update with per-axis variances ``r``; ``(None, None, d², y)`` if gated out."""
    x_new, P_new, d2, y, accepted = kernel.kalman(x, P, z, r, gate)
    if not accepted:
        return None, None, d2, y
    return _frozen(x_new), _frozen(P_new), d2, y


class CapsuleEKF:
    """EKF for the capsule's position and velocity, with gating and delayed-measurement fusion.

    Args:
        position_m: Initial position estimate, world frame [m], shape (3,).
        velocity_m_s: Initial velocity estimate [m/s] (default zero).
        position_std_m: Initial σ of each position component [m].
        velocity_std_m_s: Initial σ of each velocity component [m/s].
        t_s: Filter time [s] of the initial estimate.
        config: Tuning (default :class:`EKFConfig`).

    Typical loop (sensor samples stamped with their measurement time)::

        ekf.predict(dt_s, accel_fn)
        for m in sensor.deliver(t_s):
            ekf.update(m.position_m, m.noise_std_m, m.t_measured_s)
    """

    def __init__(
        self,
        position_m: object,
        velocity_m_s: object | None = None,
        *,
        position_std_m: float = 0.005,
        velocity_std_m_s: float = 0.01,
        t_s: float = 0.0,
        config: EKFConfig | None = None,
    ) -> None:
        if config is None:
            config = EKFConfig()
        elif not isinstance(config, EKFConfig):
            raise OutOfRangeError("config", config, "an EKFConfig")
        self._config = config
        self._q_cache: dict[float, np.ndarray] = {}
        self._cv_cache: tuple[float, np.ndarray] = (math.nan, _I6)
        self._t = 0.0
        self.accepted_count = 0
        self.rejected_count = 0
        self.reinit_count = 0
        self.stale_count = 0
        self.reset(
            position_m,
            velocity_m_s,
            position_std_m=position_std_m,
            velocity_std_m_s=velocity_std_m_s,
            t_s=t_s,
        )

    # -- state --------------------------------------------------------------------------------

    @property
    def config(self) -> EKFConfig:
        return self._config

    @property
    def t_s(self) -> float:
        """Filter time [s]: the time the current estimate refers to."""
        return self._t

    @property
    def state(self) -> np.ndarray:
        """``[p, v]`` [m, m/s], shape (6,), read-only."""
        return self._x

    @property
    def position_m(self) -> np.ndarray:
        """Estimated capsule position, world frame [m], shape (3,), read-only."""
        return self._x[:3]

    @property
    def velocity_m_s(self) -> np.ndarray:
        """Estimated capsule velocity, world frame [m/s], shape (3,), read-only."""
        return self._x[3:]

    @property
    def covariance(self) -> np.ndarray:
        """State covariance (6×6) [m², m²/s, m²/s²], read-only."""
        return self._P

    @property
    def position_std_m(self) -> np.ndarray:
        """σ of each position component [m], shape (3,)."""
        return np.sqrt(np.diag(self._P)[:3])

    @property
    def time_since_update_s(self) -> float:
        """Filter time minus the measurement time of the newest fused measurement [s].

        Counts from the last :meth:`reset` before any measurement. The caller compares it with
        its own limit to declare localization lost.
        """
        return self._t - self._t_info

    @property
    def consecutive_rejections(self) -> int:
        """Measurements rejected by the gate since the last accepted one."""
        return self._run_rejected

    def reset(
        self,
        position_m: object,
        velocity_m_s: object | None = None,
        *,
        position_std_m: float = 0.005,
        velocity_std_m_s: float = 0.01,
        t_s: float | None = None,
    ) -> None:
        """Restart from a known estimate with diagonal covariance; clears the history.

        Args:
            position_m: Position [m], shape (3,).
            velocity_m_s: Velocity [m/s], shape (3,); default zero.
            position_std_m, velocity_std_m_s: Initial σ per component [m], [m/s], > 0.
            t_s: New filter time [s]; default keeps the current one.
        """
        p = self._vec3("position_m", position_m)
        v = _ZERO3 if velocity_m_s is None else self._vec3("velocity_m_s", velocity_m_s)
        sp = positive_scalar("position_std_m", position_std_m)
        sv = positive_scalar("velocity_std_m_s", velocity_std_m_s)
        if t_s is not None:
            t = float(t_s)
            if not math.isfinite(t):
                raise NonFiniteError("t_s", t_s, "a finite time [s]")
            self._t = t
        x = _frozen(np.concatenate([p, v]))
        P = _frozen(np.diag([sp * sp] * 3 + [sv * sv] * 3))
        self._start(x, P)

    def _start(self, x: np.ndarray, P: np.ndarray) -> None:
        self._x, self._P = x, P
        self._history = [_Step(self._t, x, x, P, None, None)]
        self._t_info = self._t
        self._run_rejected = 0

    @staticmethod
    def _vec3(name: str, value: object) -> np.ndarray:
        arr = vector3(name, value)
        if arr.shape != (3,):
            raise ShapeError(name, value, "an array of shape (3,)")
        return arr

    # -- prediction ---------------------------------------------------------------------------

    def predict(self, dt_s: float, accel_fn: AccelFn | None = None) -> None:
        """Advance the estimate by ``dt_s`` [s] ≥ 0 with the modelled acceleration.

        Args:
            dt_s: Time step [s]; 0 does nothing. Split into sub-steps of ≤ ``max_step_s``.
            accel_fn: The model (see :data:`AccelFn`), evaluated once per sub-step at the
                current estimate; ``None`` is the constant-velocity model (a = 0).

        Raises:
            OutOfRangeError, NonFiniteError: ``dt_s`` is negative or not finite.
            ShapeError, NonFiniteError: ``accel_fn`` returned the wrong shapes or non-finite
                values (the filter is left unchanged at the failing sub-step).
        """
        dt = float(dt_s)
        if not (dt >= 0.0 and dt < math.inf):
            if math.isnan(dt) or math.isinf(dt):
                raise NonFiniteError("dt_s", dt_s, "a finite time step ≥ 0 [s]")
            raise OutOfRangeError("dt_s", dt_s, "a time step ≥ 0 [s]")
        if dt == 0.0:
            return
        n = math.ceil(dt / self._config.max_step_s - 1e-9)
        h = dt / n
        t0 = self._t
        for i in range(1, n + 1):
            self._step(h, t0 + dt * i / n, accel_fn)

    def predict_to(self, t_s: float, accel_fn: AccelFn | None = None) -> None:
        """Advance the estimate to absolute time ``t_s`` [s] (≥ :attr:`t_s`)."""
        t = float(t_s)
        if not math.isfinite(t):
            raise NonFiniteError("t_s", t_s, "a finite time [s]")
        dt = t - self._t
        if dt < -TIME_TOLERANCE_S:
            raise OutOfRangeError("t_s", t_s, f"a time ≥ the filter time {self._t!r} s")
        if dt > 0.0:
            self.predict(dt, accel_fn)

    def _step(self, h: float, t_new: float, accel_fn: AccelFn | None) -> None:
        x, P = self._x, self._P
        Q = self._process_noise(h)
        if accel_fn is None:
            F = self._cv_transition(h)
            x_new = x.copy()
            x_new[:3] += h * x[3:]
            P_new = kernel.propagate(F, P, Q)
            if not math.isfinite(x_new.sum() + P_new.sum()):
                raise NonFiniteError("dt_s", h, "a step that keeps the state finite")
        else:
            model_out = a, A_p, A_v = self._model(accel_fn, x[:3], x[3:])
            # The exact Jacobian F of the semi-implicit Euler map (see the module docstring).
            x_new, P_new, F, finite = kernel.predict(x, P, a, A_p, A_v, h, Q)
            # One finiteness test covers a NaN/inf model output and any numerical blow-up.
            if not finite:
                raise NonFiniteError("accel_fn", model_out, "finite acceleration and Jacobians")
        self._x, self._P, self._t = _frozen(x_new), _frozen(P_new), t_new
        self._remember(_Step(t_new, self._x, self._x, self._P, _frozen(F), Q))

    @staticmethod
    def _model(
        accel_fn: AccelFn, p: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = accel_fn(p, v)
        expected = "a tuple (a (3,), da_dp (3, 3), da_dv (3, 3))"
        try:
            a, A_p, A_v = out
            if type(a) is not np.ndarray:
                a = np.asarray(a, dtype=float)
            if type(A_p) is not np.ndarray:
                A_p = np.asarray(A_p, dtype=float)
            if type(A_v) is not np.ndarray:
                A_v = np.asarray(A_v, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError("accel_fn", out, expected) from exc
        if a.shape != (3,) or A_p.shape != (3, 3) or A_v.shape != (3, 3):
            raise ShapeError("accel_fn", out, expected)
        # Finiteness is checked once, on the propagated state and covariance (see _step).
        return a, A_p, A_v

    def _cv_transition(self, h: float) -> np.ndarray:
        h_cached, F = self._cv_cache
        if h != h_cached:
            F = _I6.copy()
            F[:3, 3:] = h * _I3
            F = _frozen(F)
            self._cv_cache = (h, F)
        return F

    def _process_noise(self, h: float) -> np.ndarray:
        # Steps take few distinct lengths (measurement intervals on the plant's clock grid):
        # build each Q once. Keyed to 1 ns, far below any effect on Q.
        key = round(h, 9)
        Q = self._q_cache.get(key)
        if Q is None:
            q = self._config.accel_psd_m2_s3
            Q = np.zeros((6, 6))
            Q[:3, :3] = (q * h**3 / 3.0) * _I3
            Q[:3, 3:] = Q[3:, :3] = (q * h**2 / 2.0) * _I3
            Q[3:, 3:] = (q * h) * _I3
            Q = _frozen(Q)
            if len(self._q_cache) > 256:
                self._q_cache.clear()
            self._q_cache[key] = Q
        return Q

    def _remember(self, step: _Step) -> None:
        hist = self._history
        hist.append(step)
        horizon = self._t - self._config.history_s
        # Keep one step at or before the horizon so a measurement right at it has an anchor.
        k = 0
        while k + 1 < len(hist) and hist[k + 1].t <= horizon:
            k += 1
        if k:
            del hist[:k]

    # -- update -------------------------------------------------------------------------------

    def update(
        self,
        z_m: object,
        noise_std_m: object = 0.0005,
        t_measured_s: float | None = None,
    ) -> UpdateResult:
        """Fuse a position measurement.

        Args:
            z_m: Measured position, world frame [m], shape (3,).
            noise_std_m: Its σ [m], > 0: a scalar for all axes or one per axis (3,).
            t_measured_s: When the capsule was at ``z_m`` [s]; ``None`` means now. Must not be
                later than the filter time (predict up to it first).

        A measurement whose squared Mahalanobis distance exceeds ``gate_chi2`` is rejected and
        leaves the estimate unchanged, except that the ``reinit_after_rejections``-th rejection
        in a row re-centres the position on it (moved to now by the estimated velocity).

        Returns:
            What happened (accepted, distance, innovation, age, steps re-propagated).

        Raises:
            ShapeError, NonFiniteError: ``z_m`` or ``noise_std_m`` has a wrong shape or NaN.
            OutOfRangeError: ``noise_std_m`` ≤ 0, or ``t_measured_s`` is in the future.
        """
        z = self._vec3("z_m", z_m)
        r = self._variances(noise_std_m)
        t_now = self._t
        age = measurement_age_s(t_measured_s, t_now)
        hist = self._history
        j = history_index(hist, t_now, age)
        if j is None:
            # Older than the history: use it now, moved by v·age, with the velocity's
            # uncertainty over that time added to its noise.
            self.stale_count += 1
            j = len(hist) - 1
            z = z + self._x[3:] * age
            r = r + np.diag(self._P)[3:] * age * age
        elif age > TIME_TOLERANCE_S:
            # Move the measurement to the stored step's time (at most half a step away).
            z = z + hist[j].x[3:] * (hist[j].t - (t_now - age))
        return self._fuse(j, z, r, age)

    @staticmethod
    def _variances(noise_std_m: object) -> np.ndarray:
        if isinstance(noise_std_m, float | int) and not isinstance(noise_std_m, bool):
            s = float(noise_std_m)  # the common case: one σ for all axes
            if not math.isfinite(s):
                raise NonFiniteError("noise_std_m", noise_std_m, "finite positive σ [m]")
            if s <= 0.0:
                raise OutOfRangeError("noise_std_m", noise_std_m, "σ > 0 [m]")
            v = s * s
            return np.array((v, v, v))
        try:
            s = np.asarray(noise_std_m, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError("noise_std_m", noise_std_m, "a positive scalar or shape (3,)") from exc
        if s.shape not in ((), (3,)):
            raise ShapeError("noise_std_m", noise_std_m, "a positive scalar or shape (3,)")
        if not np.isfinite(s).all():
            raise NonFiniteError("noise_std_m", noise_std_m, "finite positive σ [m]")
        if (s <= 0.0).any():
            raise OutOfRangeError("noise_std_m", noise_std_m, "σ > 0 [m]")
        return np.broadcast_to(s * s, (3,)).copy()

    def _fuse(self, j: int, z: np.ndarray, r: np.ndarray, age: float) -> UpdateResult:
        hist = self._history
        step = hist[j]
        x_new, P_new, d2, y = _kalman(step.x, step.P, z, r, self._config.gate_chi2)
        if x_new is None:
            self.rejected_count += 1
            self._run_rejected += 1
            n = self._config.reinit_after_rejections
            if n and self._run_rejected >= n:
                self._reinitialize(z + self._x[3:] * (self._t - step.t), r, age)
                return UpdateResult(False, True, d2, _frozen(y), age, 0)
            return UpdateResult(False, False, d2, _frozen(y), age, 0)
        self.accepted_count += 1
        self._run_rejected = 0
        self._t_info = max(self._t_info, self._t - age)
        step.meas.append((z, r))
        x_old = step.x
        step.x, step.P = x_new, P_new
        replayed = self._replay(j, x_old)
        return UpdateResult(True, False, d2, _frozen(y), age, replayed)

    def _replay(self, j: int, x_old_j: np.ndarray) -> int:
        """Re-propagate the steps after ``j`` from its corrected posterior; return their count.

        ``x_old_j`` is step j's posterior before the correction: each stored prior was
        propagated from the old posterior of the step before it, so it moves by F times the
        correction made there (exact for a linear model).
        """
        hist = self._history
        x_prev_old = x_old_j
        x_prev, P_prev = hist[j].x, hist[j].P
        for k in range(j + 1, len(hist)):
            step = hist[k]
            x_prior = step.x_prior + step.F @ (x_prev - x_prev_old)
            x, P = _frozen(x_prior), _frozen(kernel.propagate(step.F, P_prev, step.Q))
            for z, r in step.meas:
                # Re-fused without the gate: each passed it when it was first applied.
                x, P, _, _ = _kalman(x, P, z, r, math.inf)
            x_prev_old = step.x
            step.x_prior, step.x, step.P = x_prior, x, P
            x_prev, P_prev = x, P
        self._x, self._P = hist[-1].x, hist[-1].P
        return len(hist) - 1 - j

    def _reinitialize(self, z_now: np.ndarray, r: np.ndarray, age: float) -> None:
        """Re-centre the position on ``z_now`` (keep the velocity estimate and its variance)."""
        self.reinit_count += 1
        x = _frozen(np.concatenate([z_now, self._x[3:]]))
        P = np.zeros((6, 6))
        P[:3, :3] = np.diag(r)
        P[3:, 3:] = self._P[3:, 3:]
        self._start(x, _frozen(P))
        self._t_info = self._t - age
