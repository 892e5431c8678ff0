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
the ball being mutually exclusive (ρ² < 0 in (28)). Both return the force step described in
:func:`solve_step` (the most force change the bound r allows; heading given up), which never
exceeds r.

This module checks inputs and shapes the results; the arithmetic is compiled, in
:mod:`sim.controller.lsq_kernel` (one call per control tick: one SVD of B, one of the small AN,
and the scalar Newton iteration; the bench's ``control_step_us_p50`` includes it).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.controller import lsq_kernel as kernel
from sim.controller.lsq_kernel import HARD_CASE_RTOL, SECULAR_MAX_ITER, SECULAR_RTOL
from sim.errors import NonFiniteError, OutOfRangeError, ShapeError
from sim.validation import matrix, positive_scalar

__all__ = [
    "HARD_CASE_RTOL",
    "RANK_RTOL",
    "SECULAR_MAX_ITER",
    "SECULAR_RTOL",
    "StepSolution",
    "StepStatus",
    "minimize_on_sphere",
    "singularity_metric",
    "solve_step",
    "solve_step_unchecked",
]

#: Default relative rank tolerance: B counts as rank deficient when σ_min(B) ≤ this · σ_max(B).
#: At 1e-10 the equality step B⁺c is still accurate to ~1e-6 relative (cond · eps); nearer the
#: singularity it is numerical noise, and the step would hit the ball (28) anyway.
RANK_RTOL = 1e-10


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
            (NᵀAᵀAN + (λ + μ)I) k = NᵀAᵀ(b − AB⁺c), λ the damping. Zero unless the status
            is TRUST_REGION; +inf in the degenerate TRUST_REGION case ρ = 0 exactly
            (‖B⁺c‖ = r: no finite μ exists).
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
    B = _matrix("B", B, None)
    rows, cols = B.shape
    if rows > cols:
        return 0.0
    if rows == 0:
        return 1.0  # the empty product
    return float(kernel.singular_value_product(np.ascontiguousarray(B)))


def solve_step(
    A: object,
    B: object,
    b: object,
    c: object,
    r: float,
    *,
    rank_rtol: float = RANK_RTOL,
    rank_atol: float = 0.0,
    damping: float = 0.0,
) -> StepSolution:
    """Solve (23)–(25): minimize ‖A v − b‖² subject to B v = c and ‖v‖ ≤ r.

    With ``damping`` λ > 0 the cost is ‖A v − b‖² + λ ‖v‖² (damped least squares on the
    heading task; λ = 0 is the paper's problem). On B v = c, ‖v‖² = ‖B⁺c‖² + ‖k‖², so the
    damping only shrinks the null-space part k: the force equality is met exactly either way.

    Steps (the paper's sec. 2.2): v = B⁺c + N k (26) with N from the SVD of B; the bound
    becomes ‖k‖² ≤ ρ² = r² − ‖B⁺c‖² (28)/(30); k* = (AN)⁺(b − A B⁺c) (31) gives v of (32)
    when ‖k*‖ ≤ ρ; otherwise k solves (29) on ‖k‖ = ρ by complete diagonalization (Hager 2001,
    see :func:`minimize_on_sphere`). (AN)⁺ drops singular values of AN below
    max(rows, columns) · eps · σ_max(AN), as numpy's lstsq does.

    Breakdowns (reported in ``status``, never raised):

    * INFEASIBLE_BALL, ρ² < 0 (meeting (24) needs a step longer than r): v minimizes
      ‖B v − c‖ over ‖v‖ ≤ r, the most force change the bound allows (a Levenberg–Marquardt
      step on the sphere, :func:`sim.controller.lsq_kernel.force_step`). Scaling B⁺c down to
      length r instead would keep its direction, dominated by B's weakest direction, where the
      linearization is least trustworthy.
    * RANK_DEFICIENT, σ_min(B) ≤ max(rank_rtol · σ_max(B), rank_atol): the same over the
      singular directions above that tolerance; the minimum-norm least-squares solution of
      B v ≈ c when it fits in the ball.

    Args:
        A: (m, n) heading rows; b: (m,) desired heading change (cost (23)).
        B: (p, n) force rows with n ≥ p + 1; c: (p,) desired force change (equality (24)).
        r: Bound on ‖v‖ (25), > 0.
        rank_rtol: Rank tolerance on σ_min(B), relative to σ_max(B).
        rank_atol: Absolute rank tolerance on σ_min(B).
        damping: λ ≥ 0 (dimension of A², per unit of v²).

    Raises:
        ShapeError: inconsistent shapes, or n < p + 1.
        NonFiniteError: NaN or infinity in an argument, or an overflow on the way.
        OutOfRangeError: r ≤ 0, or a negative or non-finite tolerance or damping.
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
    if not 0.0 <= damping < math.inf:
        raise OutOfRangeError("damping", damping, "a finite number ≥ 0")
    # Fresh C-ordered, writable copies: the compiled kernel then meets one argument type
    # whatever the caller passed (views, Fortran order, read-only arrays), and compiles once.
    A, B, b, c = (np.array(x, dtype=np.float64, order="C") for x in (A, B, b, c))
    return solve_step_unchecked(
        A, B, b, c, r, rank_rtol=rank_rtol, rank_atol=rank_atol, damping=damping
    )


def solve_step_unchecked(
    A: np.ndarray,
    B: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    r: float,
    *,
    rank_rtol: float = RANK_RTOL,
    rank_atol: float = 0.0,
    damping: float = 0.0,
) -> StepSolution:
    """:func:`solve_step` without its input checks, for callers that build the problem.

    A (m, n) and B (p, n) must be finite float64 arrays with n ≥ p + 1, b (m,) and c (p,)
    finite float64 vectors, r > 0, and the tolerances and the damping finite and ≥ 0. The
    controller's inputs are products of checked Jacobians; the checks would cost it ~5 µs.

    Raises:
        NonFiniteError: an overflow on the way (A·N too large).
    """
    v, code, mu, s = kernel.solve_core(
        A, B, b, c, float(r), float(rank_rtol), float(rank_atol), float(damping)
    )
    if code == kernel.OVERFLOW:
        raise NonFiniteError("A", A, "entries small enough that A·N does not overflow")
    status = _STATUS[code]
    return StepSolution(
        v=v,
        status=status,
        multiplier=mu,
        heading_sacrificed=status is not StepStatus.UNCONSTRAINED,
        b_singular_values=s,
        problem=(A, B, b, c),
    )


_STATUS = {
    kernel.UNCONSTRAINED: StepStatus.UNCONSTRAINED,
    kernel.TRUST_REGION: StepStatus.TRUST_REGION,
    kernel.INFEASIBLE_BALL: StepStatus.INFEASIBLE_BALL,
    kernel.RANK_DEFICIENT: StepStatus.RANK_DEFICIENT,
}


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
        lam: Eigenvalues, of nonzero length.
        g: The rotated linear term, of the same length.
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
    y, mu = kernel.sphere_core(np.array(lam), np.array(g), float(rho), float(mu_floor), True)
    return y.tolist(), float(mu)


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
