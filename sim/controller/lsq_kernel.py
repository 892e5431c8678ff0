"""The arithmetic of :mod:`sim.controller.lsq`, compiled with numba (``cache=True``).

:mod:`sim.controller.lsq` documents the method (the paper's sec. 2.2 and Hager's complete
diagonalization) and checks the inputs; this module holds the numbers only. It is compiled
because the controller solves one problem per tick: in CPython the overhead of its ~20 numpy
calls on 3×6 blocks costs about as much as the two SVDs themselves.

Status codes returned by :func:`solve_core` (mapped to ``StepStatus`` by the caller).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

UNCONSTRAINED, TRUST_REGION, INFEASIBLE_BALL, RANK_DEFICIENT, OVERFLOW = range(5)

#: g_i counts as zero in the hard-case test when |g_i| ≤ this · max|g|. A g_i that small moves
#: the cost by about that fraction, while its secular pole becomes too narrow to resolve in μ.
HARD_CASE_RTOL = 1e-12
#: Newton on the secular equation stops when |‖y(μ)‖ − ρ| ≤ this · ρ. y is then scaled onto
#: the sphere, so this bounds the relative error of μ and of y's direction; the cost, being
#: stationary on the sphere at the solution, is off by the square of that.
SECULAR_RTOL = 1e-12
#: Iteration cap of the safeguarded Newton (it needs 3–6 on well-scaled problems).
SECULAR_MAX_ITER = 200

_EPS = float(np.finfo(np.float64).eps)


@njit(cache=True)
def _norm(x):
    """‖x‖ without overflow or underflow (scaled by max |x_i|), as math.hypot does."""
    big = 0.0
    for xi in x:
        big = max(big, abs(xi))
    if big == 0.0 or not math.isfinite(big):
        return big
    total = 0.0
    for xi in x:
        total += (xi / big) ** 2
    return big * math.sqrt(total)


@njit(cache=True)
def solve_core(A, B, b, c, r, rank_rtol, rank_atol, damping):
    """minimize ‖A v − b‖² + damping ‖v‖² s.t. B v = c, ‖v‖ ≤ r: ``(v, status, μ, σ(B))``.

    Inputs as :func:`sim.controller.lsq.solve_step_unchecked` requires (finite, consistent).
    On B v = c, ‖v‖² = ‖B⁺c‖² + ‖k‖², so the damping adds ``damping`` to every eigenvalue of
    the subproblem's Hessian (AN)ᵀAN.
    """
    m, n = A.shape
    p = B.shape[0]
    # One full SVD B = U S Vᵀ yields B⁺ (from the first p rows of Vᵀ), the orthonormal
    # null-space basis N (its last n − p rows) and the singular values for the rank test.
    U, s, Vt = np.linalg.svd(B)
    rank_tol = max(rank_rtol * s[0], rank_atol)
    if s[p - 1] <= rank_tol:
        # Breakdown (i): the force step over B's directions above the rank tolerance.
        count = 0
        while count < p and s[count] > rank_tol:
            count += 1
        return force_step(U, s, Vt, c, r, count), RANK_DEFICIENT, 0.0, s

    z = np.dot(c, U) / s  # B⁺c = V[:, :p] z, the equality part of (26)
    v0_norm = _norm(z)  # ‖B⁺c‖ (V is orthogonal)
    rho_sq = r * r - v0_norm * v0_norm  # (28)
    if rho_sq < 0.0:
        # Breakdown (ii): (24) and (25) exclude each other: the most force change within r.
        return force_step(U, s, Vt, c, r, p), INFEASIBLE_BALL, 0.0, s

    AV = np.dot(A, Vt.T)  # A in B's right-singular basis: first p columns on B⁺c, the rest on k
    M = np.ascontiguousarray(AV[:, p:])  # AN of (29)
    AV_p = np.ascontiguousarray(AV[:, :p])
    if not np.isfinite(M).all():  # A is finite, so only an overflow; LAPACK would hang on inf
        return np.zeros(n), OVERFLOW, 0.0, s
    d = b - np.dot(AV_p, z)  # b − A B⁺c
    # AN = P Σ Qᵀ gives both (AN)⁺ for (31) and the eigen-decomposition (AN)ᵀAN = Q Σ² Qᵀ
    # that complete diagonalization needs, more accurately than eigh of (AN)ᵀAN would.
    P, sigma, Qt = np.linalg.svd(M)
    e = np.dot(d, P)  # Pᵀd; entries past len(σ) lie outside the range of AN
    k = n - p
    cut = max(m, k) * _EPS * sigma[0]
    y_free = np.zeros(k)  # Qᵀk* of (31)
    lam = np.full(k, damping)  # eigenvalues of (AN)ᵀAN + damping·I (σ below the cut count 0)
    g = np.zeros(k)  # Qᵀ(AN)ᵀd
    for i in range(sigma.size):
        si = sigma[i]
        if si > cut:
            lam[i] += si * si
            g[i] = si * e[i]
            y_free[i] = g[i] / lam[i]
    free_norm = _norm(y_free)
    if free_norm * free_norm <= rho_sq:
        y, mu, status = y_free, 0.0, UNCONSTRAINED
    else:
        # (30) is active. The Hessian is PSD and g lies in its range, so μ ≥ 0 on the boundary;
        # the hard case needs ‖k*‖ ≤ ρ, just ruled out, so its test is skipped.
        y, mu = sphere_core(lam, g, math.sqrt(rho_sq), 0.0, False)
        status = TRUST_REGION
    # (26) in B's right-singular basis V = (Vᵀ)ᵀ: v = V [z; k] with k = Q y.
    coords = np.empty(n)
    coords[:p] = z
    coords[p:] = np.dot(y, Qt)
    return _bounded(np.dot(coords, Vt), r), status, mu, s


@njit(cache=True)
def force_step(U, s, Vt, c, r, count):
    """argmin ‖B v − c‖ subject to ‖v‖ ≤ r, v in the span of B's first ``count`` right-singular
    vectors (B = U S Vᵀ, s descending and > 0 over those).

    The minimum-norm least-squares step when it fits in the ball; otherwise a
    Levenberg–Marquardt step whose damping μ puts it on the sphere: in B's singular basis,
    minimize Σ s_i² y_i² − 2 s_i (Uᵀc)_i y_i on ‖y‖ = r (:func:`sphere_core`). Rather than
    scaling B⁺c down, which keeps its direction (dominated by B's weakest direction, where the
    linearization is least trustworthy), this gives up force where it is dearest.
    """
    n = Vt.shape[1]
    if count == 0:
        return np.zeros(n)
    uc = np.dot(c, np.ascontiguousarray(U[:, :count]))
    sv = s[:count]
    free = uc / sv
    if _norm(free) <= r:
        y = free
    else:
        # Convex (s_i² > 0) with the free minimizer outside: μ > 0, no hard case.
        y, _ = sphere_core(sv * sv, sv * uc, r, 0.0, False)
    return _bounded(np.dot(y, np.ascontiguousarray(Vt[:count])), r)


@njit(cache=True)
def singular_value_product(B):
    """Π σ_i(B): w = sqrt(det(B Bᵀ)) of eq. (34) for B with no more rows than columns."""
    return np.prod(np.linalg.svd(B)[1])


@njit(cache=True)
def _bounded(v, r):
    """``v`` with ‖v‖ ≤ r enforced against rounding."""
    norm_sq = np.dot(v, v)
    if norm_sq > r * r:
        return v * (r / math.sqrt(norm_sq))
    return v


@njit(cache=True)
def sphere_core(lam, g, rho, mu_floor, hard_case):
    """minimize Σ λ_i y_i² − 2 g_i y_i s.t. ‖y‖ = ρ (μ ≥ ``mu_floor``); returns ``(y, μ)``.

    See :func:`sim.controller.lsq.minimize_on_sphere`. ``hard_case=False`` skips the
    hard-case test, for callers that have ruled it out.
    """
    size = lam.size
    if rho == 0.0:
        return np.zeros(size), math.inf
    lam_min = lam.min()
    # μ = −λ_min is admissible, so the hard case may be the answer.
    if hard_case and -lam_min >= mu_floor:
        y, found = _hard_case(lam, g, rho, lam_min)
        if found:
            return y, -lam_min
    lo = max(mu_floor, -lam_min)
    g_sq_sum = 0.0
    any_g = False
    for i in range(size):
        if g[i] != 0.0:
            any_g = True
            lo = max(lo, abs(g[i]) / rho - lam[i])
            g_sq_sum += g[i] * g[i]
    if not any_g:  # g = 0 and mu_floor rules out the hard case: the interior y = 0
        return np.zeros(size), mu_floor
    hi = max(lo, math.sqrt(g_sq_sum) / rho - lam_min)
    mu = lo
    tol = SECULAR_RTOL * rho
    for _ in range(SECULAR_MAX_ITER):
        # (Σ g²/(λ+μ)², Σ g²/(λ+μ)³), or a pole: some λ + μ ≤ 0.
        s2 = s3 = 0.0
        pole = False
        for i in range(size):
            if g[i] != 0.0:
                den = lam[i] + mu
                if den <= 0.0:
                    pole = True
                    break
                t = g[i] * g[i] / (den * den)
                s2 += t
                s3 += t / den
        if pole:  # at or left of the pole at −λ_min, where ‖y‖ = ∞: go right
            lo, mu = mu, 0.5 * (mu + hi)
            continue
        norm = math.sqrt(s2)
        if abs(norm - rho) <= tol:
            break
        # Safeguarded Newton on ψ(μ) = 1/‖y(μ)‖ − 1/ρ, concave and increasing.
        psi = 1.0 / norm - 1.0 / rho
        if psi < 0.0:
            lo = mu
        else:
            hi = mu
        new = mu - psi * norm * s2 / s3  # ψ'(μ) = Σ g²/(λ+μ)³ / ‖y‖³
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if new == mu or hi - lo <= 2.0 * _EPS * max(abs(lo), abs(hi)):
            break
        mu = new
    y = np.zeros(size)
    for i in range(size):
        if g[i] != 0.0:
            y[i] = g[i] / (lam[i] + mu)
    # Land exactly on the sphere: the relative change is at the stopping tolerance.
    return y * (rho / _norm(y)), mu


@njit(cache=True)
def _hard_case(lam, g, rho, lam_min):
    """``(y(−λ_min) + τ z, True)`` if g ⟂ the eigenspace of λ_min and ‖y(−λ_min)‖ ≤ ρ."""
    size = lam.size
    g_max = np.abs(g).max()
    # Eigenvalues equal to λ_min up to rounding span its eigenspace.
    cluster_tol = 8.0 * _EPS * np.abs(lam).max()
    first = -1
    y = np.zeros(size)
    for i in range(size):
        if lam[i] - lam_min <= cluster_tol:
            if abs(g[i]) > HARD_CASE_RTOL * g_max:
                return y, False
            if first < 0:
                first = i
        else:
            y[i] = g[i] / (lam[i] - lam_min)
    gap_sq = rho * rho - np.dot(y, y)
    if gap_sq < 0.0:
        return y, False
    # Either sign of τ is optimal when g_z = 0; when g_z is tiny but not zero, its sign is
    # the one that lowers the linear term.
    y[first] = math.copysign(math.sqrt(gap_sq), g[first])
    return y, True
