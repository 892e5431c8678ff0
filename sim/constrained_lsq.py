"""The constrained least-squares step of sec. 2.2: force held exactly, heading best effort.

The controller's joint step solves the compact problem (23)–(25)::

    minimize ‖A v − b‖²   subject to   B v = c,   ‖v‖ ≤ r

with ``v = W δq``, ``b = δh_d``, ``c = δf_d``, ``A = (∂h/∂q) W⁻¹`` and ``B = (∂f/∂q) W⁻¹``.
:func:`solve_step` follows the paper: the equality (24) is eliminated with
``v = B⁺c + N k`` (26), ``N`` an orthonormal basis of null(B); the free minimizer
``k* = (AN)⁺(b − A B⁺c)`` (31) is taken when it satisfies ``‖k‖² ≤ r² − ‖B⁺c‖²`` (30), and
otherwise the trust-region subproblem (29)–(30) is solved on the boundary by Hager's complete
diagonalization (W. W. Hager, "Minimizing a quadratic over a sphere", SIAM J. Optim. 12(1),
188–208, 2001), implemented in :func:`minimize_on_sphere`.

The paper's two breakdowns are reported, not raised: B losing row rank, and the equality and
the ball being mutually exclusive (ρ² < 0 in (28)). Both return the safe step described in
:func:`solve_step`, which never exceeds the bound r.

Speed matters here (one call per control tick; the target is ≤ 25 µs for 3×6 blocks in
CPython). The code uses one SVD of B and one of the small AN, few numpy calls (each costs
~0.5 µs whatever its size) and plain Python floats for the scalar work on n − p coordinates.
Comments marked "Speed" say where that shaped the code.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.errors import NonFiniteError, OutOfRangeError, ShapeError
from sim.validation import matrix, positive_scalar

#: Default relative rank tolerance: B counts as rank deficient when σ_min(B) ≤ this · σ_max(B).
#: At 1e-10 the equality step B⁺c is still accurate to ~1e-6 relative (cond · eps); nearer the
#: singularity it is numerical noise, and the step would hit the ball (28) anyway.
RANK_RTOL = 1e-10
#: g_i counts as zero in the hard-case test when |g_i| ≤ this · max|g|. A g_i that small moves
#: the cost by about that fraction, while its secular pole becomes too narrow to resolve in μ.
HARD_CASE_RTOL = 1e-12
#: Newton on the secular equation stops when |‖y(μ)‖ − ρ| ≤ this · ρ. y is then scaled onto
#: the sphere, so this bounds the relative error of μ and of y's direction; the cost, being
#: stationary on the sphere at the solution, is off by the square of that. Speed: compared with
#: a tolerance at eps this saves the last Newton step (~1 µs) for nothing measurable.
SECULAR_RTOL = 1e-12
#: Iteration cap of the safeguarded Newton (it needs 3–6 on well-scaled problems).
SECULAR_MAX_ITER = 200

_EPS = float(np.finfo(float).eps)


class StepStatus(enum.Enum):
    """Which branch of sec. 2.2 produced the step."""

    #: k* of (31) satisfies (30): the bound is inactive and v is eq. (32).
    UNCONSTRAINED = "unconstrained"
    #: k* violates (30): k lies on the boundary ‖k‖ = ρ (complete diagonalization).
    TRUST_REGION = "trust_region"
    #: ρ² = r² − ‖B⁺c‖² < 0: meeting the force equality (24) needs a step longer than r.
    INFEASIBLE_BALL = "infeasible_ball"
    #: B lost row rank (σ_min(B) at or below the rank tolerance): (24) may be unsatisfiable.
    RANK_DEFICIENT = "rank_deficient"


@dataclass(frozen=True, slots=True)
class StepSolution:
    """Result of :func:`solve_step`.

    Attributes:
        v: The step v = W δq, shape (n,); ‖v‖ ≤ r up to one rounding (≤ r (1 + 1e-15)).
        status: The branch taken (see :class:`StepStatus`).
        multiplier: μ ≥ 0, the Lagrange multiplier of ‖v‖² ≤ r² for the cost (23), so that
            (NᵀAᵀAN + μI) k = NᵀAᵀ(b − AB⁺c). Zero unless the status is TRUST_REGION; +inf in
            the degenerate TRUST_REGION case ρ = 0 exactly (‖B⁺c‖ = r: no finite μ exists).
        heading_sacrificed: True exactly when the status is not UNCONSTRAINED, i.e. the heading
            cost was not minimized freely over the force-consistent steps: either the bound r
            cut the heading correction short (TRUST_REGION), or the force could not be met
            within r and the heading was ignored (INFEASIBLE_BALL, RANK_DEFICIENT). It stays
            False when the free minimum itself is not zero (AN rank deficient, as at a wrist
            singularity): ``cost`` tells the heading error that remains.
        b_singular_values: Singular values of B, descending; their product is w of eq. (34).
        problem: (A, B, b, c) as solved, for the residuals.

    The residuals are computed on first use (the controller measures its own, after limits):

    * ``equality_residual``: ‖B v − c‖; at rounding level unless the status is
      INFEASIBLE_BALL or RANK_DEFICIENT.
    * ``cost``: ‖A v − b‖², the heading cost (23) of the step.
    """

    v: np.ndarray
    status: StepStatus
    multiplier: float
    heading_sacrificed: bool
    b_singular_values: np.ndarray
    problem: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

    @property
    def equality_residual(self) -> float:
        _, B, _, c = self.problem
        return math.hypot(*(B @ self.v - c).tolist())

    @property
    def cost(self) -> float:
        A, _, b, _ = self.problem
        return math.hypot(*(A @ self.v - b).tolist()) ** 2


def singularity_metric(B: object) -> float:
    """w = sqrt(det(B Bᵀ)) of eq. (34), computed as the product of B's singular values.

    The product avoids forming B Bᵀ, which squares the condition number (det can then come
    out slightly negative). w = 0 when B has more rows than columns.
    """
    B = matrix("B", B, (None, None))
    rows, cols = B.shape
    if rows > cols:
        return 0.0
    return float(np.prod(np.linalg.svd(B, compute_uv=False)))


def solve_step(
    A: object,
    B: object,
    b: object,
    c: object,
    r: float,
    *,
    rank_rtol: float = RANK_RTOL,
    rank_atol: float = 0.0,
) -> StepSolution:
    """Solve (23)–(25): minimize ‖A v − b‖² subject to B v = c and ‖v‖ ≤ r.

    Steps (the paper's sec. 2.2): v = B⁺c + N k (26) with N from the SVD of B; the bound
    becomes ‖k‖² ≤ ρ² = r² − ‖B⁺c‖² (28)/(30); k* = (AN)⁺(b − A B⁺c) (31) gives v of (32)
    when ‖k*‖ ≤ ρ; otherwise k solves (29) on ‖k‖ = ρ by complete diagonalization (Hager 2001,
    see :func:`minimize_on_sphere`). (AN)⁺ drops singular values of AN below
    max(rows, columns) · eps · σ_max(AN), as numpy's lstsq does.

    Breakdowns (reported in ``status``, never raised):

    * RANK_DEFICIENT, σ_min(B) ≤ max(rank_rtol · σ_max(B), rank_atol): v is the minimum-norm
      least-squares solution of B v ≈ c (over the singular values above that tolerance),
      scaled down to length r if longer.
    * INFEASIBLE_BALL, ρ² < 0: v = B⁺c · r / ‖B⁺c‖, the step of length r that keeps the
      direction of the force change best.

    Args:
        A: (m, n) heading rows; b: (m,) desired heading change (cost (23)).
        B: (p, n) force rows with n ≥ p + 1; c: (p,) desired force change (equality (24)).
        r: Bound on ‖v‖ (25), > 0.
        rank_rtol, rank_atol: Rank tolerances on σ_min(B), relative to σ_max(B) and absolute.

    Raises:
        ShapeError: inconsistent shapes, or n < p + 1.
        NonFiniteError: NaN or infinity in an argument, or an overflow on the way.
        OutOfRangeError: r ≤ 0, or a negative or non-finite tolerance.
    """
    A = _matrix("A", A, None)
    m, n = A.shape
    B = _matrix("B", B, n)
    p = B.shape[0]
    if m < 1 or p < 1 or n < p + 1:
        raise ShapeError("B", B, f"1 ≤ rows ≤ columns − 1 = {n - 1}, with rows(A) ≥ 1")
    b = _vector("b", b, m)
    c = _vector("c", c, p)
    r = positive_scalar("r", r)
    if not 0.0 <= rank_rtol < math.inf:
        raise OutOfRangeError("rank_rtol", rank_rtol, "a finite number ≥ 0")
    if not 0.0 <= rank_atol < math.inf:
        raise OutOfRangeError("rank_atol", rank_atol, "a finite number ≥ 0")
    return solve_step_unchecked(A, B, b, c, r, rank_rtol=rank_rtol, rank_atol=rank_atol)


def solve_step_unchecked(
    A: np.ndarray,
    B: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    r: float,
    *,
    rank_rtol: float = RANK_RTOL,
    rank_atol: float = 0.0,
) -> StepSolution:
    """:func:`solve_step` without its input checks, for callers that build the problem.

    A (m, n) and B (p, n) must be finite float64 arrays with n ≥ p + 1, b (m,) and c (p,)
    finite float64 vectors, r > 0 and the tolerances finite and ≥ 0. The controller's inputs
    are products of checked Jacobians; the checks would cost it ~5 µs a tick.

    Raises:
        NonFiniteError: an overflow on the way (A·N, or the step).
    """
    m, n = A.shape
    p = B.shape[0]
    # One full SVD B = U S Vᵀ yields B⁺ (from the first p rows of Vᵀ), the orthonormal
    # null-space basis N (its last n − p rows) and the singular values for the rank test.
    U, s, Vt = _svd(B)
    s_list = s.tolist()
    rank_tol = max(rank_rtol * s_list[0], rank_atol)
    if s_list[-1] <= rank_tol:
        return _rank_deficient(A, B, b, c, r, U, s, Vt, rank_tol)

    z = (c @ U) / s  # B⁺c = V[:, :p] z, the equality part of (26)
    z_list = z.tolist()
    v0_norm = math.hypot(*z_list)  # ‖B⁺c‖ (V is orthogonal); hypot does not overflow
    rho_sq = r * r - v0_norm * v0_norm  # (28)
    if rho_sq < 0.0:
        v = (z * (r / v0_norm)) @ Vt[:p]
        return _finish(A, B, b, c, r, v, StepStatus.INFEASIBLE_BALL, 0.0, s)

    AV = A @ Vt.T  # A in B's right-singular basis: first p columns act on B⁺c, the rest on k
    M = AV[:, p:]  # AN of (29)
    if not _all_finite(M):  # A is finite, so only an overflow; LAPACK would hang on inf
        raise NonFiniteError("A", A, "entries small enough that A·N does not overflow")
    d = b - AV[:, :p] @ z  # b − A B⁺c
    # AN = P Σ Qᵀ gives both (AN)⁺ for (31) and the eigen-decomposition (AN)ᵀAN = Q Σ² Qᵀ
    # that complete diagonalization needs, more accurately than eigh of (AN)ᵀAN would.
    P, sigma, Qt = _svd(M)
    # Speed: the scalar work on the n − p coordinates is cheaper in Python floats than numpy.
    sig = sigma.tolist()
    e = (d @ P).tolist()  # Pᵀd; entries past len(sig) lie outside the range of AN
    cut = max(m, n - p) * _EPS * sig[0]
    y_free = [0.0] * (n - p)  # Qᵀk* of (31)
    lam = [0.0] * (n - p)  # eigenvalues of (AN)ᵀAN (0 past rows(A) and below the cut)
    g = [0.0] * (n - p)  # Qᵀ(AN)ᵀd
    for i, si in enumerate(sig):
        if si > cut:
            y_free[i] = e[i] / si
            lam[i] = si * si
            g[i] = si * e[i]
    if math.hypot(*y_free) ** 2 <= rho_sq:
        y, mu, status = y_free, 0.0, StepStatus.UNCONSTRAINED
    else:
        # (30) is active. The Hessian is PSD and g lies in its range, so μ ≥ 0 on the boundary;
        # the hard case needs ‖k*‖ ≤ ρ, just ruled out, so its test is skipped.
        y, mu = _sphere(lam, g, math.sqrt(rho_sq), 0.0, hard_case=False)
        status = StepStatus.TRUST_REGION
    # (26) in B's right-singular basis V = (Vᵀ)ᵀ: v = V [z; k] with k = Q y.
    # Speed: list concatenation and np.dot on lists avoid np.concatenate and array builds.
    v = np.dot(z_list + np.dot(y, Qt).tolist(), Vt)
    return _finish(A, B, b, c, r, v, status, mu, s)


def minimize_on_sphere(
    lam: Sequence[float], g: Sequence[float], rho: float, mu_floor: float = -math.inf
) -> tuple[list[float], float]:
    """Hager's complete diagonalization: minimize Σ λ_i y_i² − 2 g_i y_i subject to ‖y‖ = ρ.

    This is the quadratic kᵀHk − 2 ((AN)ᵀd)ᵀk of (29) in the eigenbasis H = Q Λ Qᵀ, y = Qᵀk,
    g = Qᵀ(AN)ᵀd (W. W. Hager, "Minimizing a quadratic over a sphere", SIAM J. Optim. 12(1),
    188–208, 2001). The global minimizer is y_i = g_i / (λ_i + μ) with μ ≥ −λ_min solving the
    secular equation Σ g_i² / (λ_i + μ)² = ρ². μ is found by safeguarded Newton on
    ψ(μ) = 1/‖y(μ)‖ − 1/ρ, which is concave and increasing, so Newton started left of the
    root climbs to it monotonically; an iterate that leaves the bracket is replaced by
    bisection. The bracket is max(−λ_min, max_i |g_i|/ρ − λ_i) ≤ μ ≤ ‖g‖/ρ − λ_min.

    Hard case (g orthogonal to the eigenspace of λ_min, and ‖y(−λ_min)‖ ≤ ρ over the other
    components): μ = −λ_min and y = y(−λ_min) + τ z, z a unit eigenvector of λ_min and τ chosen
    so that ‖y‖ = ρ. For the convex (29)–(30) this needs λ_min = 0 and ‖k*‖ ≤ ρ, which
    :func:`solve_step` settles before calling here; the branch serves indefinite λ.

    Args:
        lam, g: Eigenvalues and the rotated linear term, of the same nonzero length.
        rho: Sphere radius ≥ 0.
        mu_floor: Extra lower bound on μ. With 0 the result is also the minimizer over the
            ball ‖y‖ ≤ ρ, provided the caller knows that the free minimizer lies outside it.

    Returns:
        (y, μ) with ‖y‖ = ρ up to rounding. Degenerate cases: μ = +inf when ρ = 0 (no finite
        multiplier exists); (0, mu_floor) when g = 0 and mu_floor > −λ_min (the ball
        minimizer is then the interior point 0).
    """
    lam = [float(x) for x in lam]
    g = [float(x) for x in g]
    if not lam or len(lam) != len(g):
        raise ShapeError("g", g, f"a nonempty sequence as long as lam ({len(lam)})")
    if not all(map(math.isfinite, lam + g)):
        raise NonFiniteError("lam, g", (lam, g), "finite numbers")
    if not 0.0 <= rho < math.inf:
        raise OutOfRangeError("rho", rho, "a finite number ≥ 0")
    if math.isnan(mu_floor) or mu_floor == math.inf:
        raise OutOfRangeError("mu_floor", mu_floor, "a number < inf")
    return _sphere(lam, g, float(rho), float(mu_floor))


def _sphere(lam: list[float], g: list[float], rho: float, mu_floor: float, hard_case=True):
    """:func:`minimize_on_sphere` without the input checks (the hot path of solve_step).

    ``hard_case=False`` skips the hard-case test, for callers that have ruled it out.
    """
    if rho == 0.0:
        return [0.0] * len(lam), math.inf
    lam_min = min(lam)
    # μ = −λ_min is admissible, so the hard case may be the answer.
    if hard_case and -lam_min >= mu_floor:
        y = _hard_case(lam, g, rho, lam_min)
        if y is not None:
            return y, -lam_min

    terms = [(li, gi * gi) for li, gi in zip(lam, g, strict=True) if gi != 0.0]
    if not terms:  # g = 0 and mu_floor rules out the hard case: the interior y = 0
        return [0.0] * len(lam), mu_floor
    lo = max(mu_floor, -lam_min, *[math.sqrt(gg) / rho - li for li, gg in terms])
    hi = max(lo, math.sqrt(sum([gg for _, gg in terms])) / rho - lam_min)
    mu = lo
    tol = SECULAR_RTOL * rho
    for _ in range(SECULAR_MAX_ITER):
        # (Σ g²/(λ+μ)², Σ g²/(λ+μ)³), inline: this loop is the solver's scalar hot spot.
        s2 = s3 = 0.0
        for li, gg in terms:
            den = li + mu
            if den <= 0.0:
                break
            t = gg / (den * den)
            s2 += t
            s3 += t / den
        else:
            norm = math.sqrt(s2)
            if abs(norm - rho) <= tol:
                break
            psi = 1.0 / norm - 1.0 / rho
            if psi < 0.0:
                lo = mu
            else:
                hi = mu
            new = mu - psi * norm * s2 / s3  # Newton, with ψ'(μ) = Σ g²/(λ+μ)³ / ‖y‖³
            if not lo < new < hi:
                new = 0.5 * (lo + hi)
            if new == mu or hi - lo <= 2.0 * _EPS * max(abs(lo), abs(hi)):
                break
            mu = new
            continue
        # At or left of the pole at −λ_min, where ‖y‖ = ∞: go right.
        lo, mu = mu, 0.5 * (mu + hi)
    y = [gi / (li + mu) if gi != 0.0 else 0.0 for li, gi in zip(lam, g, strict=True)]
    # Land exactly on the sphere: the relative change is at the stopping tolerance.
    scale = rho / math.hypot(*y)
    return [yi * scale for yi in y], mu


def _hard_case(lam: list[float], g: list[float], rho: float, lam_min: float):
    """y(−λ_min) + τ z if g ⟂ the eigenspace of λ_min and ‖y(−λ_min)‖ ≤ ρ, else None."""
    g_max = max(map(abs, g))
    # Eigenvalues equal to λ_min up to rounding span its eigenspace.
    cluster_tol = 8.0 * _EPS * max(map(abs, lam))
    cluster = [i for i, li in enumerate(lam) if li - lam_min <= cluster_tol]
    if any(abs(g[i]) > HARD_CASE_RTOL * g_max for i in cluster):
        return None
    y = [
        0.0 if i in cluster else gi / (li - lam_min)
        for i, (li, gi) in enumerate(zip(lam, g, strict=True))
    ]
    gap_sq = rho * rho - math.fsum(yi * yi for yi in y)
    if gap_sq < 0.0:
        return None
    # Either sign of τ is optimal when g_z = 0; when g_z is tiny but not zero, its sign is
    # the one that lowers the linear term.
    j = cluster[0]
    y[j] = math.copysign(math.sqrt(gap_sq), g[j])
    return y


def _load_svd():
    """Return a full SVD ``a -> (U, s, Vt)`` for finite float64 matrices.

    Speed: on 3×6 blocks numpy.linalg.svd spends about half of its ~9 µs in its Python wrapper
    (errstate, type dispatch). The gufunc underneath does the work; it is used directly if it
    exists and agrees with the public function on a probe, else the public function is.
    Callers pass finite input only, for which the wrapper's convergence check never fires.
    """
    try:
        from numpy.linalg import _umath_linalg

        gufunc = _umath_linalg.svd_f
        probe = np.array([[1.0, 2.0, 0.5, -1.0], [0.0, -1.0, 3.0, 2.0], [4.0, 0.0, 1.0, 1.0]])
        u, s, vt = gufunc(probe, signature="d->ddd")
        if (
            u.shape == (3, 3)
            and vt.shape == (4, 4)
            and np.allclose(s, np.linalg.svd(probe, compute_uv=False), rtol=1e-12, atol=0.0)
            and np.allclose((u * s) @ vt[:3], probe, rtol=0.0, atol=1e-12)
            and np.allclose(vt @ vt.T, np.eye(4), rtol=0.0, atol=1e-12)
        ):
            return lambda a: gufunc(a, signature="d->ddd")
    except (ImportError, AttributeError, TypeError, ValueError):
        pass
    return np.linalg.svd


_svd = _load_svd()


def _all_finite(x: np.ndarray) -> bool:
    """True when every entry of ``x`` is finite.

    Speed: one dot product (~0.3 µs) instead of isfinite + all (~1 µs). NaN and inf always
    make it non-finite; an overflow of the squares is a false "no" that the exact test settles.
    """
    flat = x.ravel()
    return math.isfinite(flat.dot(flat)) or bool(np.isfinite(flat).all())


def _matrix(name: str, value: object, cols: int | None) -> np.ndarray:
    """:func:`sim.validation.matrix` with a fast accept path for finite float64 arrays."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 2
        and (cols is None or value.shape[1] == cols)
        and _all_finite(value)
    ):
        return value
    return matrix(name, value, (None, cols))  # converts, or raises the typed error


def _vector(name: str, value: object, length: int) -> np.ndarray:
    """Return ``value`` as a finite float vector of shape (length,), else raise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, value, f"a numeric vector of shape ({length},)") from exc
    if arr.shape != (length,):
        raise ShapeError(name, value, f"a vector of shape ({length},)")
    if not _all_finite(arr):
        raise NonFiniteError(name, value, "finite numbers")
    return arr


def _rank_deficient(A, B, b, c, r, U, s, Vt, rank_tol) -> StepSolution:
    """Breakdown (i): the minimum-norm least-squares solution of B v ≈ c, cut to length r."""
    keep = s > rank_tol
    v = ((c @ U[:, keep]) / s[keep]) @ Vt[: s.size][keep]
    norm = math.hypot(*v.tolist())
    if norm > r:
        v = v * (r / norm)
    return _finish(A, B, b, c, r, v, StepStatus.RANK_DEFICIENT, 0.0, s)


def _finish(A, B, b, c, r, v, status, mu, s) -> StepSolution:
    """Enforce ‖v‖ ≤ r against rounding; the residuals are left to the result's properties."""
    norm_sq = float(v.dot(v))
    if norm_sq > r * r:
        v = v * (r / math.sqrt(norm_sq))
    elif not math.isfinite(norm_sq):  # finite inputs, yet an overflow
        raise NonFiniteError("result", None, "finite intermediate values (inputs too large)")
    return StepSolution(
        v=v,
        status=status,
        multiplier=mu,
        heading_sacrificed=status is not StepStatus.UNCONSTRAINED,
        b_singular_values=s,
        problem=(A, B, b, c),
    )
