"""The step of sec. 2.2, eqs. (23)–(34), against scipy's constrained minimizer and the paper."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import null_space, orth
from scipy.optimize import minimize

from sim.controller.lsq import (
    StepSolution,
    StepStatus,
    minimize_on_sphere,
    singularity_metric,
    solve_step,
)
from sim.errors import NonFiniteError, OutOfRangeError, ShapeError

N_PROBLEMS = 200
COST_RTOL = 1e-6
COST_ATOL = 1e-12
EQ_TOL = 1e-9
NORM_RTOL = 1e-12


# --- independent helpers (numpy/scipy only, nothing from the module under test) -------------


def reference(A, B, b, c, r, rng, n_starts=3, lam=0.0):
    """Best feasible SLSQP value of (23)–(25) (tight tolerances) over several starts; with
    ``lam`` > 0 of the damped cost ‖A v − b‖² + lam ‖v‖²."""
    n = A.shape[1]
    constraints = [
        {"type": "eq", "fun": lambda v: B @ v - c, "jac": lambda v: B},
        {"type": "ineq", "fun": lambda v: np.array([r * r - v @ v]), "jac": lambda v: -2 * v[None]},
    ]
    v_eq = np.linalg.pinv(B) @ c
    starts = [v_eq * min(1.0, r / np.linalg.norm(v_eq)), np.zeros(n)]
    starts += [rng.normal(size=n) * r / np.sqrt(n) for _ in range(n_starts - 2)]
    best = None
    for x0 in starts:
        res = minimize(
            lambda v: float(np.sum((A @ v - b) ** 2) + lam * v @ v),
            x0,
            jac=lambda v: 2 * A.T @ (A @ v - b) + 2 * lam * v,
            constraints=constraints,
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 1000},
        )
        v = res.x
        feasible = np.linalg.norm(B @ v - c) <= EQ_TOL * (1 + np.linalg.norm(c))
        if feasible and v @ v <= r * r * (1 + 1e-9) and (best is None or res.fun < best):
            best = res.fun
    assert best is not None, "no SLSQP start converged to a feasible point"
    return best


def free_solution(A, B, b, c):
    """(B⁺c, k*, N) of eqs. (26) and (31), with numpy's pinv and scipy's null_space."""
    N = null_space(B)
    v0 = np.linalg.pinv(B) @ c
    k = np.linalg.pinv(A @ N) @ (b - A @ v0)
    return v0, k, N


def random_problem(rng, m=3, p=3, n=6):
    scale = rng.uniform(0.3, 3.0)
    return (
        rng.normal(size=(m, n)) * scale,
        rng.normal(size=(p, n)),
        rng.normal(size=m),
        rng.normal(size=p) * rng.uniform(0.05, 1.0),
    )


def active_radius(rng, v0, k, lo=0.02, hi=0.9):
    """An r for which (30) is active: ρ² is a fraction of ‖k*‖²."""
    return float(np.sqrt(v0 @ v0 + rng.uniform(lo, hi) * (k @ k)))


def check_solution(sol: StepSolution, A, B, b, c, r):
    """The fields say what the step does, and the step respects (24) and (25)."""
    v = sol.v
    assert v.shape == (A.shape[1],)
    assert np.linalg.norm(v) <= r * (1 + NORM_RTOL)
    assert sol.cost == pytest.approx(np.sum((A @ v - b) ** 2), rel=1e-12, abs=1e-24)
    assert sol.equality_residual == pytest.approx(np.linalg.norm(B @ v - c), rel=1e-9, abs=1e-15)
    np.testing.assert_allclose(sol.b_singular_values, np.linalg.svd(B, compute_uv=False))
    assert sol.heading_sacrificed == (sol.status is not StepStatus.UNCONSTRAINED)


def assert_matches_reference(sol, A, B, b, c, r, rng):
    check_solution(sol, A, B, b, c, r)
    assert sol.equality_residual <= EQ_TOL
    ref = reference(A, B, b, c, r, rng)
    assert abs(sol.cost - ref) <= COST_RTOL * abs(ref) + COST_ATOL, (sol.cost, ref)


def assert_kkt(sol, A, B, b, c):
    """Stationarity of (29)–(30) with the reported μ: (AN)ᵀ(ANk − d) + μ k = 0, μ ≥ 0."""
    N = null_space(B)
    k = N.T @ sol.v
    d = b - A @ (np.linalg.pinv(B) @ c)
    M = A @ N
    grad = M.T @ (M @ k - d) + sol.multiplier * k
    scale = np.linalg.norm(M.T @ d) + sol.multiplier * np.linalg.norm(k)
    assert sol.multiplier >= 0
    assert np.linalg.norm(grad) <= 1e-9 * scale


def hard_case_problem(rng, sigma_min):
    """A whose AN has prescribed singular values and b with g = (AN)ᵀd ⟂ the λ_min eigenvector.

    AN = P Σ Qᵀ; d = b − AB⁺c is built orthogonal to P's last column, so g = Q Σ Pᵀd has no
    component along Q's last column, the eigenvector of λ_min = σ_min² of (AN)ᵀAN.
    """
    B = rng.normal(size=(3, 6))
    N = null_space(B)
    R = orth(B.T)  # row space of B
    P = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    sig = np.array([rng.uniform(1.5, 3.0), rng.uniform(0.8, 1.4), sigma_min])
    A = P @ np.diag(sig) @ Q.T @ N.T + rng.normal(size=(3, 3)) @ R.T
    c = rng.normal(size=3) * 0.3
    d = P[:, :2] @ rng.normal(size=2)
    b = d + A @ (np.linalg.pinv(B) @ c)
    return A, B, b, c


# --- the three kinds of regular problems against scipy ---------------------------------------


def test_trust_region_inactive_matches_scipy_and_eq_32():
    rng = np.random.default_rng(11)
    for _ in range(N_PROBLEMS):
        A, B, b, c = random_problem(rng)
        v0, k, N = free_solution(A, B, b, c)
        v_free = v0 + N @ k  # eq. (32)
        r = float(np.linalg.norm(v_free) * rng.uniform(1.05, 3.0))
        sol = solve_step(A, B, b, c, r)
        assert sol.status is StepStatus.UNCONSTRAINED
        assert sol.multiplier == 0.0
        assert not sol.heading_sacrificed
        np.testing.assert_allclose(sol.v, v_free, rtol=1e-9, atol=1e-12 * np.linalg.norm(v_free))
        assert_matches_reference(sol, A, B, b, c, r, rng)


def test_trust_region_active_matches_scipy():
    rng = np.random.default_rng(12)
    for _ in range(N_PROBLEMS):
        A, B, b, c = random_problem(rng)
        v0, k, _ = free_solution(A, B, b, c)
        r = active_radius(rng, v0, k)
        sol = solve_step(A, B, b, c, r)
        assert sol.status is StepStatus.TRUST_REGION
        assert sol.heading_sacrificed
        assert sol.multiplier > 0
        assert np.linalg.norm(sol.v) == pytest.approx(r, rel=1e-12)  # (30) holds with equality
        assert_kkt(sol, A, B, b, c)
        assert_matches_reference(sol, A, B, b, c, r, rng)


@pytest.mark.parametrize("lam", [0.01, 0.3, 3.0])
def test_damped_heading_cost_matches_scipy(lam):
    """damping λ: minimize ‖A v − b‖² + λ‖v‖² on B v = c, ‖v‖ ≤ r; force still met exactly."""
    rng = np.random.default_rng(21)
    statuses = set()
    for _ in range(60):
        A, B, b, c = random_problem(rng)
        v0, k, _ = free_solution(A, B, b, c)
        r = float(np.linalg.norm(v0) + rng.uniform(0.05, 2.0) * np.linalg.norm(k))
        sol = solve_step(A, B, b, c, r, damping=lam)
        statuses.add(sol.status)
        check_solution(sol, A, B, b, c, r)
        assert sol.equality_residual <= EQ_TOL
        ours = sol.cost + lam * float(sol.v @ sol.v)
        ref = reference(A, B, b, c, r, rng, lam=lam)
        assert abs(ours - ref) <= COST_RTOL * abs(ref) + COST_ATOL, (ours, ref)
        # Damping shrinks the null-space part: never a longer step than undamped.
        assert np.linalg.norm(sol.v) <= np.linalg.norm(solve_step(A, B, b, c, r).v) * (1 + 1e-12)
    assert statuses == {StepStatus.UNCONSTRAINED, StepStatus.TRUST_REGION}


def test_hard_case_geometry_matches_scipy():
    """g ⟂ eigenvector of the smallest eigenvalue of (AN)ᵀAN: the secular pole at −λ_min vanishes.

    For the convex (29)–(30) Hager's hard case proper (μ = −λ_min) cannot occur with λ_min > 0;
    what this geometry tests is that the secular solve does not rely on that pole.
    """
    rng = np.random.default_rng(13)
    for _ in range(N_PROBLEMS):
        A, B, b, c = hard_case_problem(rng, sigma_min=rng.uniform(0.05, 0.6))
        v0, k, N = free_solution(A, B, b, c)
        M = A @ N
        z_min = np.linalg.eigh(M.T @ M)[1][:, 0]
        g = M.T @ (b - A @ v0)
        assert abs(g @ z_min) <= 1e-12 * np.linalg.norm(g)  # the construction holds
        fraction = 10.0 ** rng.uniform(-6.0, np.log10(0.999))  # ρ² / ‖k*‖², down to tiny ρ
        r = float(np.sqrt(v0 @ v0 + fraction * (k @ k)))
        sol = solve_step(A, B, b, c, r)
        assert sol.status is StepStatus.TRUST_REGION
        assert_kkt(sol, A, B, b, c)
        assert_matches_reference(sol, A, B, b, c, r, rng)


def test_rank_deficient_heading_block_matches_scipy():
    """λ_min = 0 (AN of rank 2, as when heading is lost at a wrist singularity): g ⟂ null(AN).

    This is where Hager's hard case lives for the convex problem: with (30) inactive the
    minimizers form a line, and the step must be the minimum-norm one, (AN)⁺ of eq. (31).
    """
    rng = np.random.default_rng(14)
    for i in range(N_PROBLEMS):
        A, B, b, c = hard_case_problem(rng, sigma_min=0.0)
        d_extra = (
            np.linalg.svd(A @ null_space(B))[0][:, 2] * rng.choice([-1, 1]) * rng.uniform(0.5, 2)
        )
        b = b + d_extra  # a heading error that no step can correct
        v0, k, N = free_solution(A, B, b, c)
        active = i % 2 == 0
        r = active_radius(rng, v0, k) if active else float(np.linalg.norm(v0 + N @ k) * 1.5)
        sol = solve_step(A, B, b, c, r)
        expected = StepStatus.TRUST_REGION if active else StepStatus.UNCONSTRAINED
        assert sol.status is expected
        if not active:
            np.testing.assert_allclose(sol.v, v0 + N @ k, rtol=1e-8, atol=1e-10)
            assert sol.cost > 1e-6  # heading error remains, yet nothing was sacrificed
        assert_kkt(sol, A, B, b, c)
        assert_matches_reference(sol, A, B, b, c, r, rng)


@pytest.mark.parametrize(("m", "p", "n"), [(3, 2, 5), (4, 3, 4), (1, 3, 6), (2, 3, 7)])
def test_other_sizes_match_scipy(m, p, n):
    rng = np.random.default_rng(15 + m + 10 * p + 100 * n)
    for i in range(40):
        A, B, b, c = random_problem(rng, m, p, n)
        v0, k, N = free_solution(A, B, b, c)
        r = active_radius(rng, v0, k) if i % 2 else float(np.linalg.norm(v0 + N @ k) * 1.2)
        sol = solve_step(A, B, b, c, r)
        assert sol.status in (StepStatus.UNCONSTRAINED, StepStatus.TRUST_REGION)
        assert_matches_reference(sol, A, B, b, c, r, rng)


# --- the paper's remark after eq. (32) --------------------------------------------------------


def test_unconstrained_step_equals_pseudoinverse_of_rank_five_jacobian():
    """With J_FA = [B; A] of rank five and δd in its range, v* of (32) is J_FA⁺ δd of eq. (15).

    δd in the range of J is what a consistent request looks like: the heading rows of J_FA are
    dependent on the force rows (rank 5 of 6), and δh must respect that dependency. The second
    half shows the claim is not vacuous: for an inconsistent δd the two differ, and only the
    constrained step keeps the force equality (21).
    """
    rng = np.random.default_rng(21)
    for _ in range(N_PROBLEMS):
        U = np.linalg.qr(rng.normal(size=(6, 5)))[0]
        V = np.linalg.qr(rng.normal(size=(6, 5)))[0]
        J = U @ np.diag(rng.uniform(0.2, 3.0, size=5)) @ V.T
        assert np.linalg.matrix_rank(J) == 5
        B, A = J[:3], J[3:]
        delta_d = J @ rng.normal(size=6)
        v_pinv = np.linalg.pinv(J) @ delta_d
        r = 10.0 * float(np.linalg.norm(v_pinv))
        sol = solve_step(A, B, delta_d[3:], delta_d[:3], r)
        assert sol.status is StepStatus.UNCONSTRAINED
        np.testing.assert_allclose(sol.v, v_pinv, rtol=1e-8, atol=1e-10 * np.linalg.norm(v_pinv))

        inconsistent = delta_d + null_space(J.T)[:, 0] * rng.uniform(0.5, 2.0)  # ⟂ range(J)
        v_pinv = np.linalg.pinv(J) @ inconsistent
        sol = solve_step(A, B, inconsistent[3:], inconsistent[:3], 10.0 * np.linalg.norm(v_pinv))
        assert sol.equality_residual <= EQ_TOL
        assert np.linalg.norm(B @ v_pinv - inconsistent[:3]) > 1e-3


# --- the paper's two breakdowns ---------------------------------------------------------------


def force_reference(B, c, r, rng, v):
    """Least ‖B x − c‖² over ‖x‖ ≤ r by SLSQP from three starts (one is the solver's ``v``)."""
    ball = {
        "type": "ineq",
        "fun": lambda x: np.array([r * r - x @ x]),
        "jac": lambda x: -2 * x[None],
    }
    best = math.inf
    for x0 in (np.zeros(B.shape[1]), v, rng.normal(size=B.shape[1]) * r / 3):
        res = minimize(
            lambda x: float(np.sum((B @ x - c) ** 2)), x0,
            jac=lambda x: 2 * B.T @ (B @ x - c), constraints=[ball], method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 1000},
        )  # fmt: skip
        if res.x @ res.x <= r * r * (1 + 1e-9):
            best = min(best, float(res.fun))
    return best


def test_infeasible_ball_returns_the_most_force_change_the_bound_allows():
    """ρ² < 0: v minimizes ‖B v − c‖ over ‖v‖ ≤ r (vs SLSQP), better than B⁺c scaled to r."""
    rng = np.random.default_rng(31)
    better = 0
    for _ in range(N_PROBLEMS):
        A, B, b, c = random_problem(rng)
        v0 = np.linalg.pinv(B) @ c
        r = float(np.linalg.norm(v0) * rng.uniform(0.01, 0.99))  # ρ² < 0 in (28)
        sol = solve_step(A, B, b, c, r)
        check_solution(sol, A, B, b, c, r)
        assert sol.status is StepStatus.INFEASIBLE_BALL
        assert sol.heading_sacrificed
        assert sol.multiplier == 0.0
        assert np.linalg.norm(sol.v) == pytest.approx(r, rel=1e-9)  # on the sphere
        ours = sol.equality_residual**2
        assert ours <= force_reference(B, c, r, rng, sol.v) * (1 + COST_RTOL) + COST_ATOL
        scaled = float(np.linalg.norm(B @ (v0 * r / np.linalg.norm(v0)) - c) ** 2)
        assert ours <= scaled * (1 + 1e-12)
        better += ours < scaled * (1 - 1e-6)
    assert better > N_PROBLEMS // 2  # and strictly better, on most problems


def test_rank_deficient_b_returns_the_bounded_force_step():
    rng = np.random.default_rng(32)
    for i in range(N_PROBLEMS):
        A, B, b, c = random_problem(rng)
        B[2] = B[0] * rng.normal() + B[1] * rng.normal()  # rank 2: (24) generally unsatisfiable
        v_ls = np.linalg.lstsq(B, c, rcond=1e-10)[0]  # minimum-norm least squares
        r = float(np.linalg.norm(v_ls) * (2.0 if i % 2 else rng.uniform(0.05, 0.95)))
        sol = solve_step(A, B, b, c, r)
        check_solution(sol, A, B, b, c, r)
        assert sol.status is StepStatus.RANK_DEFICIENT
        assert sol.heading_sacrificed
        if i % 2:  # the least-squares step fits in the ball: it is the answer
            np.testing.assert_allclose(sol.v, v_ls, rtol=1e-7, atol=1e-9 * np.linalg.norm(v_ls))
        else:
            ours = sol.equality_residual**2
            assert ours <= force_reference(B, c, r, rng, sol.v) * (1 + COST_RTOL) + COST_ATOL
        # Never a component along null(B): it would cost length and buy no force.
        assert np.linalg.norm(null_space(B).T @ sol.v) <= 1e-9 * np.linalg.norm(v_ls)


def test_rank_tolerances():
    rng = np.random.default_rng(33)
    A, B, b, c = random_problem(rng)
    U, s, Vt = np.linalg.svd(B)
    B_ill = (U * [1.0, 0.5, 1e-6]) @ Vt[:3]  # full rank, condition number 1e6
    r = 1e9
    assert solve_step(A, B_ill, b, c, r).status is StepStatus.UNCONSTRAINED
    assert solve_step(A, B_ill, b, c, r, rank_rtol=1e-5).status is StepStatus.RANK_DEFICIENT
    assert solve_step(A, B_ill, b, c, r, rank_atol=1e-5).status is StepStatus.RANK_DEFICIENT
    zero = solve_step(A, np.zeros((3, 6)), b, c, r)
    assert zero.status is StepStatus.RANK_DEFICIENT
    assert np.all(zero.v == 0.0)


# --- eq. (34) ---------------------------------------------------------------------------------


def test_singularity_metric_is_sqrt_det_b_bt():
    rng = np.random.default_rng(41)
    for _ in range(N_PROBLEMS):
        B = rng.normal(size=(3, 6)) * rng.uniform(0.1, 10.0)
        w = singularity_metric(B)
        assert w == pytest.approx(np.sqrt(np.linalg.det(B @ B.T)), rel=1e-9)
        A, _, b, c = random_problem(rng)
        sol = solve_step(A, B, b, c, 1.0)
        assert np.prod(sol.b_singular_values) == pytest.approx(w, rel=1e-12)


def test_singularity_metric_vanishes_without_full_row_rank():
    rng = np.random.default_rng(42)
    for _ in range(50):
        B = rng.normal(size=(3, 6))
        B[2] = B[0] * rng.normal() + B[1] * rng.normal()
        assert singularity_metric(B) <= 1e-13 * np.linalg.norm(B) ** 3
    B[1] = 0.0
    assert singularity_metric(B) == 0.0
    assert singularity_metric(np.zeros((3, 6))) == 0.0
    assert singularity_metric(rng.normal(size=(4, 3))) == 0.0  # more rows than columns


# --- Hager's sphere problem, including the genuine hard case ---------------------------------


def sphere_reference(lam, g, rho, rng, n_starts=4):
    """Best of several SLSQP runs of min Σ λ y² − 2 g·y on ‖y‖ = ρ."""
    lam, g = np.asarray(lam), np.asarray(g)

    def f(y):
        return float(lam @ y**2 - 2 * g @ y)

    best = None
    for _ in range(n_starts):
        x0 = rng.normal(size=lam.size)
        res = minimize(
            f,
            x0 * rho / np.linalg.norm(x0),
            jac=lambda y: 2 * lam * y - 2 * g,
            constraints=[{"type": "eq", "fun": lambda y: y @ y - rho**2, "jac": lambda y: 2 * y}],
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 1000},
        )
        if abs(np.linalg.norm(res.x) - rho) <= 1e-8 * rho and (best is None or res.fun < best):
            best = res.fun
    assert best is not None, "no SLSQP start converged to the sphere"
    return best


@pytest.mark.parametrize("hard", [False, True])
def test_minimize_on_sphere_indefinite_matches_scipy(hard):
    """Hager's problem with indefinite λ; with ``hard`` g ⟂ the λ_min eigenspace (case 2)."""
    rng = np.random.default_rng(51 + hard)
    for _ in range(N_PROBLEMS // 2):
        size = int(rng.integers(2, 6))
        lam = np.sort(rng.normal(size=size) * 2.0)
        g = rng.normal(size=size)
        if hard:
            g[0] = 0.0
            y_rest = g[1:] / (lam[1:] - lam[0])
            rho = float(np.linalg.norm(y_rest) * rng.uniform(1.01, 3.0))  # ‖y(−λ_min)‖ < ρ
        else:
            rho = float(rng.uniform(0.1, 3.0))
        y, mu = minimize_on_sphere(lam.tolist(), g.tolist(), rho)
        y = np.array(y)
        assert np.linalg.norm(y) == pytest.approx(rho, rel=1e-12)
        # Hager's optimality conditions: (Λ + μI) y = g with Λ + μI positive semidefinite.
        assert mu >= -lam[0] - 1e-12 * max(1.0, abs(lam[0]))
        np.testing.assert_allclose((lam + mu) * y, g, atol=1e-9 * (1 + np.abs(g).max()))
        if hard:
            assert mu == pytest.approx(-lam[0], rel=1e-12)
        cost = float(lam @ y**2 - 2 * g @ y)
        ref = sphere_reference(lam, g, rho, rng)
        assert cost <= ref + COST_RTOL * abs(ref) + COST_ATOL, (cost, ref)


def test_minimize_on_sphere_degenerate_and_bad_input():
    y, mu = minimize_on_sphere([1.0, 2.0], [0.5, 0.5], 0.0)
    assert y == [0.0, 0.0] and mu == np.inf
    y, mu = minimize_on_sphere([1.0, 2.0], [0.0, 0.0], 1.0, mu_floor=0.0)
    assert y == [0.0, 0.0] and mu == 0.0  # the ball minimizer is interior
    with pytest.raises(ShapeError):
        minimize_on_sphere([1.0, 2.0], [1.0], 1.0)
    with pytest.raises(NonFiniteError):
        minimize_on_sphere([1.0, np.nan], [1.0, 1.0], 1.0)
    with pytest.raises(OutOfRangeError):
        minimize_on_sphere([1.0], [1.0], -1.0)


# --- input checks and the result type ---------------------------------------------------------


def good_inputs():
    rng = np.random.default_rng(61)
    A, B, b, c = random_problem(rng)
    return {"A": A, "B": B, "b": b, "c": c, "r": 1.0}


@pytest.mark.parametrize("name", ["A", "B", "b", "c"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises(name, bad):
    kwargs = good_inputs()
    arr = kwargs[name].copy()
    arr.flat[1] = bad
    kwargs[name] = arr
    with pytest.raises(NonFiniteError) as info:
        solve_step(**kwargs)
    assert info.value.argument == name


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("A", np.ones(6)),
        ("A", np.ones((3, 5))),
        ("B", np.ones((3, 5))),
        ("B", np.ones((6, 6))),  # no null space left: n < rows(B) + 1
        ("B", np.ones((1, 2, 6))),
        ("b", np.ones(2)),
        ("b", np.ones((3, 1))),
        ("c", np.ones(4)),
        ("c", "abc"),
    ],
)
def test_bad_shape_raises(name, value):
    kwargs = good_inputs()
    kwargs[name] = value
    with pytest.raises(ShapeError):
        solve_step(**kwargs)


@pytest.mark.parametrize("r", [0.0, -1.0, -1e-300])
def test_non_positive_bound_raises(r):
    with pytest.raises(OutOfRangeError):
        solve_step(**{**good_inputs(), "r": r})


def test_bad_damping_raises():
    A, B, b, c = random_problem(np.random.default_rng(5))
    for bad in (-1e-3, math.inf, math.nan):
        with pytest.raises(OutOfRangeError) as info:
            solve_step(A, B, b, c, 1.0, damping=bad)
        assert info.value.argument == "damping"


def test_bad_bound_and_tolerances_raise():
    with pytest.raises(NonFiniteError):
        solve_step(**{**good_inputs(), "r": np.nan})
    with pytest.raises(OutOfRangeError):
        solve_step(**good_inputs(), rank_rtol=-1.0)
    with pytest.raises(OutOfRangeError):
        solve_step(**good_inputs(), rank_atol=np.nan)


def test_accepts_lists_and_returns_frozen_result():
    kwargs = good_inputs()
    from_arrays = solve_step(**kwargs)
    as_lists = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in kwargs.items()}
    from_lists = solve_step(**as_lists)
    np.testing.assert_array_equal(from_arrays.v, from_lists.v)
    with pytest.raises(dataclasses.FrozenInstanceError):
        from_arrays.multiplier = 0.0  # type: ignore[misc]
