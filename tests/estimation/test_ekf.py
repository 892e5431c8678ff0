"""The capsule EKF on synthetic motion: accuracy, consistency (NEES), gating, latency, inputs.

Truth comes from exact discretizations (matrix exponential, Van Loan for the noise) of linear
models, so the filter's own discretization and its process-noise model are what is tested.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from sim.errors import InvalidInputError, NonFiniteError, OutOfRangeError, ShapeError
from sim.estimation.ekf import CHI2_3DOF_999, CapsuleEKF, EKFConfig
from sim.estimation.localization import PositionSensor, SensorConfig

SIGMA_M = 0.0005  # the paper-like camera noise, per axis
I3 = np.eye(3)


def oscillator(omega_rad_s: float, zeta: float):
    """Mass-spring-damper about the origin: (accel_fn, continuous A (6×6))."""
    K = omega_rad_s**2 * I3
    C = 2.0 * zeta * omega_rad_s * I3

    def accel_fn(p, v):
        return -K @ p - C @ v, -K, -C

    A = np.zeros((6, 6))
    A[:3, 3:] = I3
    A[3:, :3] = -K
    A[3:, 3:] = -C
    return accel_fn, A


def discretize(A: np.ndarray, q: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact (Φ, Q_d) of ẋ = A x + [0; I] w, E[w wᵀ] = q I δ (Van Loan)."""
    G = np.vstack([np.zeros((3, 3)), I3])
    M = np.zeros((12, 12))
    M[:6, :6] = -A
    M[:6, 6:] = q * G @ G.T
    M[6:, 6:] = A.T
    E = expm(M * dt)
    Phi = E[6:, 6:].T
    return Phi, Phi @ E[:6, 6:]


def simulate(A, q, dt, n, x0, rng) -> np.ndarray:
    """Truth states at t = dt, 2 dt, ..., n dt, shape (n, 6)."""
    Phi, Qd = discretize(A, q, dt)
    L = np.linalg.cholesky(Qd) if q > 0 else np.zeros((6, 6))
    x = np.asarray(x0, dtype=float)
    out = np.empty((n, 6))
    for k in range(n):
        x = Phi @ x + L @ rng.standard_normal(6)
        out[k] = x
    return out


def track(truth, dt, rng, *, accel_fn, q_filter, sigma=SIGMA_M, x0_guess=None):
    """Filter noisy positions of ``truth`` sampled every ``dt``; return (errors (n, 6), NEES)."""
    guess = np.zeros(6) if x0_guess is None else x0_guess
    ekf = CapsuleEKF(
        guess[:3],
        guess[3:],
        position_std_m=0.01,
        velocity_std_m_s=0.03,
        config=EKFConfig(accel_psd_m2_s3=q_filter),
    )
    err = np.empty_like(truth)
    nees = np.empty(len(truth))
    for k, x in enumerate(truth):
        ekf.predict(dt, accel_fn)
        ekf.update(x[:3] + sigma * rng.standard_normal(3), sigma)
        e = ekf.state - x
        err[k] = e
        nees[k] = e @ np.linalg.solve(ekf.covariance, e)
    return err, nees, ekf


def rms(e: np.ndarray) -> float:
    """RMS per axis of an (n, 3) error array."""
    return float(np.sqrt(np.mean(e**2)))


def test_constant_velocity_motion() -> None:
    rng = np.random.default_rng(0)
    dt = 1 / 90
    n = 90 * 20
    v = np.array([0.004, -0.003, 0.002])  # a few mm/s, like the paper's maneuvers
    t = dt * np.arange(1, n + 1)[:, None]
    truth = np.hstack([np.array([0.0, 0.0, -0.22]) + v * t, np.broadcast_to(v, (n, 3))])
    err, _, ekf = track(
        truth, dt, rng, accel_fn=None, q_filter=1e-7, x0_guess=np.r_[0, 0, -0.22, 0, 0, 0]
    )
    settled = err[n // 4 :]
    pos_rms = rms(settled[:, :3])
    vel_rms = rms(settled[:, 3:])
    print(f"CV 90 Hz: pos RMS {pos_rms * 1e3:.3f} mm, vel RMS {vel_rms * 1e3:.3f} mm/s")
    # Seeds 0–19 (AMD EPYC): position RMS 0.15–0.18 σ, first velocity RMS 6.1–15.6 mm/s,
    # settled 0.11–0.13 mm/s, last second's 0.08–0.17 mm/s, 0–3 rejected; the bounds are 2× the
    # worst.
    assert pos_rms < 0.5 * SIGMA_M
    # Velocity converges from a 5 mm/s initial error to well under 1 mm/s.
    assert rms(err[:9, 3:]) > 2e-3
    assert vel_rms < 0.5e-3
    assert rms(err[-90:, 3:]) < 0.35e-3
    assert ekf.rejected_count <= 6


def test_oscillator_with_true_model_beats_the_noise_and_is_consistent() -> None:
    accel_fn, A = oscillator(math.pi, 0.05)
    q = 1e-5
    dt = 1 / 90
    n = 90 * 10
    burn = 180
    pos_err, vel_err, nees_all = [], [], []
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        x0 = np.r_[rng.normal(0, 0.004, 3), rng.normal(0, 0.01, 3)]
        truth = simulate(A, q, dt, n, x0, rng)
        err, nees, _ = track(truth, dt, rng, accel_fn=accel_fn, q_filter=q)
        pos_err.append(err[burn:, :3])
        vel_err.append(err[burn:, 3:])
        nees_all.append(nees[burn:])
        if seed == 0:
            first_vel = rms(err[:9, 3:])
    pos_rms = rms(np.concatenate(pos_err))
    vel_rms = rms(np.concatenate(vel_err))
    nees_mean = float(np.mean(nees_all))
    per_run = np.mean(nees_all, axis=1)
    print(
        f"oscillator 90 Hz: pos RMS {pos_rms * 1e3:.3f} mm, vel RMS {vel_rms * 1e3:.3f} mm/s, "
        f"NEES mean {nees_mean:.2f} (runs {per_run.min():.2f}..{per_run.max():.2f})"
    )
    # 20 sets of 20 seeds (AMD EPYC; this one's 100–119, then 120–139, ..., 480–499): position
    # RMS 0.32–0.33 σ, velocity RMS 1.23–1.29 mm/s and 0.08–0.17 of the first, NEES mean
    # 5.69–6.28, outside the 99.9 % quantile 0.03–0.32 %; the bounds are 2× the worst (the
    # NEES band 2× the worst set's distance from 6).
    assert pos_rms < 0.66 * SIGMA_M
    assert vel_rms < 2.6e-3
    assert vel_rms < 0.34 * first_vel
    # NEES ~ χ²(6) if consistent: mean 6. Errors are correlated over time, so the band is
    # set by the run-to-run spread, not by 2·6/N.
    assert 5.35 < nees_mean < 6.65
    # Few samples of a consistent filter fall outside the χ²(6) 99.9 % quantile (22.46).
    assert np.mean(np.concatenate(nees_all) > 22.46) < 0.0065


def test_covariance_stays_symmetric_positive_definite() -> None:
    accel_fn, A = oscillator(2 * math.pi, 0.1)
    rng = np.random.default_rng(3)
    truth = simulate(A, 1e-4, 1 / 90, 2000, np.zeros(6), rng)
    # A tiny noise makes the update nearly singular; the Joseph form keeps P sane.
    _, _, ekf = track(truth, 1 / 90, rng, accel_fn=accel_fn, q_filter=1e-4, sigma=1e-7)
    P = ekf.covariance
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


def test_outlier_is_rejected_by_the_gate() -> None:
    accel_fn, A = oscillator(math.pi, 0.05)
    rng = np.random.default_rng(4)
    truth = simulate(A, 1e-5, 1 / 90, 300, np.r_[0.003, 0, 0, 0, 0, 0], rng)
    _, _, ekf = track(truth, 1 / 90, rng, accel_fn=accel_fn, q_filter=1e-5)
    before_x, before_P = ekf.state.copy(), ekf.covariance.copy()
    rejected = ekf.rejected_count
    jump = truth[-1, :3] + np.array([50 * SIGMA_M, 0, 0])
    res = ekf.update(jump, SIGMA_M)
    assert not res.accepted and not res.reinitialized
    assert res.mahalanobis_sq > CHI2_3DOF_999
    assert ekf.rejected_count == rejected + 1
    assert ekf.consecutive_rejections == 1
    assert np.array_equal(ekf.state, before_x)
    assert np.array_equal(ekf.covariance, before_P)
    # A good measurement next is taken and ends the run of rejections.
    assert ekf.update(truth[-1, :3], SIGMA_M).accepted
    assert ekf.consecutive_rejections == 0


def test_real_jump_recentres_after_consecutive_rejections() -> None:
    ekf = CapsuleEKF([0, 0, -0.22], position_std_m=SIGMA_M, velocity_std_m_s=1e-3)
    moved = np.array([0.02, 0, -0.22])
    results = []
    for _ in range(5):
        ekf.predict(1 / 90)
        results.append(ekf.update(moved, SIGMA_M))
    assert [r.accepted for r in results] == [False] * 5
    assert [r.reinitialized for r in results] == [False] * 4 + [True]
    assert ekf.reinit_count == 1
    np.testing.assert_allclose(ekf.position_m, moved, atol=1e-6)
    np.testing.assert_allclose(ekf.position_std_m, SIGMA_M)
    ekf.predict(1 / 90)
    assert ekf.update(moved, SIGMA_M).accepted


def test_true_model_tracks_better_than_constant_velocity_at_30_hz() -> None:
    accel_fn, A = oscillator(2 * math.pi, 0.1)
    q = 1e-4
    dt = 1 / 30
    n = 30 * 20
    burn = 60
    q_grid = [1e-5, 1e-4, 1e-3, 1e-2, 1e-1]
    model_pos, model_vel = [], []
    cv_pos = {qc: [] for qc in q_grid}
    cv_vel = {qc: [] for qc in q_grid}
    for seed in range(5):
        rng = np.random.default_rng(200 + seed)
        truth = simulate(A, q, dt, n, np.r_[0.004, -0.002, 0.003, 0, 0, 0], rng)
        z_seed = 300 + seed  # the same measurements for every filter
        err, _, _ = track(truth, dt, np.random.default_rng(z_seed), accel_fn=accel_fn, q_filter=q)
        model_pos.append(err[burn:, :3])
        model_vel.append(err[burn:, 3:])
        for qc in q_grid:
            err, _, _ = track(truth, dt, np.random.default_rng(z_seed), accel_fn=None, q_filter=qc)
            cv_pos[qc].append(err[burn:, :3])
            cv_vel[qc].append(err[burn:, 3:])
    m_pos, m_vel = rms(np.concatenate(model_pos)), rms(np.concatenate(model_vel))
    best_cv_pos = min(rms(np.concatenate(v)) for v in cv_pos.values())
    best_cv_vel = min(rms(np.concatenate(v)) for v in cv_vel.values())
    print(
        f"30 Hz: model pos {m_pos * 1e3:.3f} mm vel {m_vel * 1e3:.2f} mm/s; best CV pos "
        f"{best_cv_pos * 1e3:.3f} mm vel {best_cv_vel * 1e3:.2f} mm/s"
    )
    # Against the constant-velocity filter at its best q for each figure separately.
    assert m_pos < 0.9 * best_cv_pos
    assert m_vel < 0.75 * best_cv_vel
    assert m_pos < 0.75 * SIGMA_M


def test_predict_splits_long_steps() -> None:
    accel_fn, _ = oscillator(2 * math.pi, 0.1)
    cfg = EKFConfig(max_step_s=0.01)
    a = CapsuleEKF([0.01, 0, 0], [0, 0.02, 0], config=cfg)
    b = CapsuleEKF([0.01, 0, 0], [0, 0.02, 0], config=cfg)
    a.predict(0.05, accel_fn)
    for _ in range(5):
        b.predict(0.01, accel_fn)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-12, atol=1e-18)
    assert a.t_s == pytest.approx(0.05)
    a.predict_to(0.08, accel_fn)
    assert a.t_s == pytest.approx(0.08)
    a.predict(0.0, accel_fn)
    assert a.t_s == pytest.approx(0.08)


def test_delayed_measurements_match_on_time_fusion_for_a_linear_model() -> None:
    """Re-propagation with the stored linearization is exact for a linear model."""
    accel_fn, A = oscillator(2 * math.pi, 0.1)
    plant_dt = 1e-3
    latency_s = 0.05
    n = 3000
    rng = np.random.default_rng(5)
    truth = simulate(A, 1e-4, plant_dt, n, np.r_[0.004, 0, 0, 0, 0.01, 0], rng)
    cfg = EKFConfig(accel_psd_m2_s3=1e-4)
    on_time = CapsuleEKF(np.zeros(3), config=cfg)
    late = CapsuleEKF(np.zeros(3), config=cfg)
    queue: list[tuple[float, np.ndarray]] = []
    replayed = []
    for i, x in enumerate(truth):
        t = (i + 1) * plant_dt
        on_time.predict(plant_dt, accel_fn)
        late.predict(plant_dt, accel_fn)
        if i % 11 == 0:  # ≈ 90 Hz
            z = x[:3] + SIGMA_M * rng.standard_normal(3)
            on_time.update(z, SIGMA_M)
            queue.append((t, z))
        while queue and queue[0][0] + latency_s <= t + 1e-9:
            t_m, z = queue.pop(0)
            res = late.update(z, SIGMA_M, t_measured_s=t_m)
            assert res.age_s == pytest.approx(latency_s, abs=1e-9)
            replayed.append(res.replayed_steps)
    # Both now hold the same measurements (those of the last 50 ms are still in flight for
    # `late`): compare at a delivery instant, after the last one.
    assert set(replayed) == {50}
    assert late.accepted_count == on_time.accepted_count - len(queue)
    assert late.stale_count == 0
    # Feed the rest and compare.
    for t_m, z in queue:
        late.update(z, SIGMA_M, t_measured_s=t_m)
    np.testing.assert_allclose(late.state, on_time.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(late.covariance, on_time.covariance, rtol=1e-9, atol=1e-20)
    assert late.time_since_update_s == pytest.approx(on_time.time_since_update_s, abs=1e-9)


def test_delayed_measurements_nearly_match_on_time_fusion_for_a_nonlinear_model() -> None:
    """With a stiffening spring, re-propagation with stored Jacobians is first-order accurate."""
    omega, zeta, beta = 2 * math.pi, 0.1, 1.6e6  # the cubic term doubles the stiffness at 5 mm

    def accel_fn(p, v):
        pp = p @ p
        a = -(omega**2 + beta * pp) * p - 2 * zeta * omega * v
        da_dp = -(omega**2 + beta * pp) * I3 - 2 * beta * np.outer(p, p)
        return a, da_dp, -2 * zeta * omega * I3

    plant_dt, latency_s, n = 1e-3, 0.05, 3000
    x = np.r_[0.006, -0.003, 0.002, 0, 0.01, 0]
    truth = []
    for _ in range(n):  # RK4, no process noise
        f = lambda s: np.r_[s[3:], accel_fn(s[:3], s[3:])[0]]  # noqa: E731
        k1 = f(x)
        k2 = f(x + 0.5 * plant_dt * k1)
        k3 = f(x + 0.5 * plant_dt * k2)
        k4 = f(x + plant_dt * k3)
        x = x + plant_dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        truth.append(x)
    rng = np.random.default_rng(12)
    cfg = EKFConfig(accel_psd_m2_s3=1e-4)
    on_time = CapsuleEKF(np.zeros(3), config=cfg)
    late = CapsuleEKF(np.zeros(3), config=cfg)
    queue: list[tuple[float, np.ndarray]] = []
    for i, x in enumerate(truth):
        t = (i + 1) * plant_dt
        on_time.predict(plant_dt, accel_fn)
        late.predict(plant_dt, accel_fn)
        if i % 11 == 0:
            z = x[:3] + SIGMA_M * rng.standard_normal(3)
            on_time.update(z, SIGMA_M)
            queue.append((t, z))
        while queue and queue[0][0] + latency_s <= t + 1e-9:
            t_m, z = queue.pop(0)
            late.update(z, SIGMA_M, t_measured_s=t_m)
    # Hand over the samples still in flight; then both have fused the same measurements, and
    # differ only by the linearization error of the re-propagation (models evaluated at the
    # uncorrected estimates).
    for t_m, z in queue:
        late.update(z, SIGMA_M, t_measured_s=t_m)
    final_gap = np.linalg.norm(late.position_m - on_time.position_m)
    print(f"nonlinear, 50 ms late: final gap to on-time fusion {final_gap * 1e6:.2f} µm")
    # Seeds 0–19 (AMD EPYC): the gap 0.001–0.010 σ; the bound is 2× the worst.
    assert final_gap < 0.021 * SIGMA_M


def test_sensor_latency_history_beats_fusing_late_samples_as_current() -> None:
    """The plant loop at 1 kHz with the simulated camera 60 ms late (and on time, for scale)."""
    # Lightly damped, so that the capsule still moves when the errors are taken: damped at
    # ζ 0.1 it had all but come to rest after 3 s, and what the latency costs (the claim) was
    # lost in the noise of the seeds (history / naive 0.62–0.92).
    accel_fn, A = oscillator(2 * math.pi, 0.02)
    plant_dt = 1e-3
    n = 10_000
    rng = np.random.default_rng(6)
    truth = simulate(A, 1e-4, plant_dt, n, np.r_[0.004, -0.002, 0, 0, 0.01, 0], rng)
    results = {}
    cases = (
        ("on time", 0.0, 0.25, True),
        ("history", 0.06, 0.25, True),  # fused at its time, later steps re-propagated
        ("shifted", 0.06, 0.0, True),  # fused now, moved by v · age, noise inflated
        ("naive", 0.06, 0.25, False),  # fused now as if current
    )
    for label, latency_s, history_s, stamped in cases:
        sensor = PositionSensor(SensorConfig(rate_hz=90.0, latency_s=latency_s), seed=9)
        ekf = CapsuleEKF(np.zeros(3), config=EKFConfig(accel_psd_m2_s3=1e-4, history_s=history_s))
        err = []
        for i, x in enumerate(truth):
            t = (i + 1) * plant_dt
            sensor.sample(t, x[:3])
            ekf.predict(plant_dt, accel_fn)
            for m in sensor.deliver(t):
                ekf.update(m.position_m, m.noise_std_m, m.t_measured_s if stamped else None)
            err.append(ekf.position_m - x[:3])
        results[label] = rms(np.array(err[2000:]))
    print(
        "90 Hz, pos RMS: "
        + ", ".join(f"{k} {v * 1e3:.3f} mm" for k, v in results.items())
        + " (60 ms latency except on time)"
    )
    # Seeds 0–19 for the truth, the sensor's 3 more (AMD EPYC): on time 0.40–0.48 σ, history
    # 0.64–0.78 σ; history / shifted 0.83–0.96, shifted / naive 0.38–0.68. Each bound keeps
    # 2× the worst seed's margin (on time 0.95 σ; history 2.1 % under shifted, shifted 16 %
    # under naive: half the worst's 4.2 % and 32 %), but history under σ, the claim itself.
    assert results["on time"] < 0.95 * SIGMA_M
    # 60 ms of prediction costs accuracy, whatever the method ...
    assert results["on time"] < results["history"]
    # ... but fusing at the measurement time costs much less than ignoring the latency.
    assert results["history"] < 0.979 * results["shifted"]
    assert results["shifted"] < 0.84 * results["naive"]
    assert results["history"] < SIGMA_M


def test_stale_measurement_beyond_history_is_still_used() -> None:
    ekf = CapsuleEKF([0, 0, 0], [0.01, 0, 0], config=EKFConfig(history_s=0.05))
    for _ in range(100):
        ekf.predict(1e-3)
    res = ekf.update([0, 0, 0], SIGMA_M, t_measured_s=0.0)
    assert res.accepted and ekf.stale_count == 1
    assert res.age_s == pytest.approx(0.1)
    # Where the capsule was 0.1 s ago, moved by v · age = 1 mm: where the estimate is.
    np.testing.assert_allclose(res.innovation_m, [0, 0, 0], atol=1e-9)


def test_time_since_update_detects_localization_loss() -> None:
    ekf = CapsuleEKF([0, 0, -0.22])
    for _ in range(30):
        ekf.predict(1e-3)
    assert ekf.time_since_update_s == pytest.approx(0.03)
    ekf.update([0, 0, -0.22], SIGMA_M, t_measured_s=0.02)
    assert ekf.time_since_update_s == pytest.approx(0.01)
    # An older one does not make the information older.
    ekf.update([0, 0, -0.22], SIGMA_M, t_measured_s=0.01)
    assert ekf.time_since_update_s == pytest.approx(0.01)
    # Rejected measurements do not count as information.
    ekf.update([0.1, 0, -0.22], SIGMA_M)
    assert ekf.time_since_update_s == pytest.approx(0.01)
    # Without measurements the position uncertainty grows.
    std0 = ekf.position_std_m.copy()
    ekf.predict(1.0)
    assert ekf.time_since_update_s == pytest.approx(1.01)
    assert np.all(ekf.position_std_m > std0)
    ekf.reset([0, 0, -0.2], t_s=5.0)
    assert ekf.t_s == 5.0 and ekf.time_since_update_s == 0.0


def test_per_axis_noise() -> None:
    ekf = CapsuleEKF([0, 0, 0], position_std_m=0.01)
    ekf.update([0.01, 0.01, 0.01], [1e-4, 1e-2, 1e-1])
    x = ekf.position_m
    assert x[0] > 0.0099 and 0.004 < x[1] < 0.006 and x[2] < 0.0002


def test_state_is_read_only() -> None:
    ekf = CapsuleEKF([0, 0, 0])
    with pytest.raises(ValueError):
        ekf.position_m[0] = 1.0
    with pytest.raises(ValueError):
        ekf.covariance[0, 0] = 1.0


def _bad_accel_shape(p, v):
    return np.zeros(2), np.zeros((3, 3)), np.zeros((3, 3))


def _bad_accel_nan(p, v):
    return np.zeros(3), np.full((3, 3), np.nan), np.zeros((3, 3))


def _bad_accel_arity(p, v):
    return np.zeros(3)


@pytest.mark.parametrize(
    ("call", "error", "argument"),
    [
        (lambda f: f.update([0, math.nan, 0], SIGMA_M), NonFiniteError, "z_m"),
        (lambda f: f.update([0, 0], SIGMA_M), ShapeError, "z_m"),
        (lambda f: f.update([[0, 0, 0]], SIGMA_M), ShapeError, "z_m"),
        (lambda f: f.update([0, 0, 0], 0.0), OutOfRangeError, "noise_std_m"),
        (lambda f: f.update([0, 0, 0], -1e-3), OutOfRangeError, "noise_std_m"),
        (lambda f: f.update([0, 0, 0], [1e-3, 1e-3]), ShapeError, "noise_std_m"),
        (lambda f: f.update([0, 0, 0], math.nan), NonFiniteError, "noise_std_m"),
        (lambda f: f.update([0, 0, 0], SIGMA_M, 1.0), OutOfRangeError, "t_measured_s"),
        (lambda f: f.update([0, 0, 0], SIGMA_M, math.nan), NonFiniteError, "t_measured_s"),
        (lambda f: f.predict(-1e-3), OutOfRangeError, "dt_s"),
        (lambda f: f.predict(math.nan), NonFiniteError, "dt_s"),
        (lambda f: f.predict(math.inf), NonFiniteError, "dt_s"),
        (lambda f: f.predict_to(-1.0), OutOfRangeError, "t_s"),
        (lambda f: f.predict(1e-3, _bad_accel_shape), ShapeError, "accel_fn"),
        (lambda f: f.predict(1e-3, _bad_accel_nan), NonFiniteError, "accel_fn"),
        (lambda f: f.predict(1e-3, _bad_accel_arity), ShapeError, "accel_fn"),
        (lambda f: f.reset([0, 0, 0], position_std_m=0.0), OutOfRangeError, "position_std_m"),
        (lambda f: f.reset([0, 0, 0], [0, 0]), ShapeError, "velocity_m_s"),
        (lambda f: f.reset([0, 0, 0], t_s=math.nan), NonFiniteError, "t_s"),
    ],
)
def test_bad_inputs_raise_typed_errors(call, error, argument) -> None:
    ekf = CapsuleEKF([0, 0, 0])
    before = ekf.state.copy()
    with pytest.raises(error) as info:
        call(ekf)
    assert info.value.argument == argument
    assert isinstance(info.value, InvalidInputError)
    assert np.array_equal(ekf.state, before)


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"accel_psd_m2_s3": -1.0}, "accel_psd_m2_s3"),
        ({"gate_chi2": 0.0}, "gate_chi2"),
        ({"reinit_after_rejections": -1}, "reinit_after_rejections"),
        ({"reinit_after_rejections": 2.5}, "reinit_after_rejections"),
        ({"history_s": -0.1}, "history_s"),
        ({"max_step_s": 0.0}, "max_step_s"),
    ],
)
def test_bad_config_raises_typed_errors(kwargs, argument) -> None:
    with pytest.raises(InvalidInputError) as info:
        EKFConfig(**kwargs)
    assert info.value.argument == argument


def test_gate_can_be_disabled() -> None:
    ekf = CapsuleEKF([0, 0, 0], position_std_m=SIGMA_M, config=EKFConfig(gate_chi2=math.inf))
    assert ekf.update([1.0, 0, 0], SIGMA_M).accepted
