"""The gate's prediction (:func:`sim.gate.predict_path`) compiled end to end with numba.

One call iterates, per control period: the arm's forward kinematics and magnet-frame Jacobian
(:func:`arm_pose_jacobian`, its placements and axes read from the pinocchio model), J_A, the
dipole linearization (:func:`sim.magnetics.dipole_kernel.linearization`), J_FA, the PID's
proportional force, the capped δf and δh, the constrained least-squares step
(:func:`solve_small`: :func:`sim.controller.lsq_kernel.solve_core` without LAPACK, as numba's
SVD and ``@`` call LAPACK and BLAS, ≈ 1–5 µs each on these 3×6 blocks, more than the
arithmetic; its breakdowns return ``lsq_kernel``'s own force step), joint locking and speed
limits, and w. The arithmetic is the Python path's
(:meth:`sim.controller.capsule_controller.CapsuleController.joint_step` iterated by
:func:`sim.gate.predict_path`), written once more for the compiler;
``tests/test_gate_kernel.py`` binds the two (the kinematics to pinocchio, the solver to
``solve_core``), so this copy cannot drift silently.
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.arm.model import ArmMagnet
from sim.controller.lsq import RANK_RTOL
from sim.controller.lsq_kernel import (
    INFEASIBLE_BALL,
    RANK_DEFICIENT,
    TRUST_REGION,
    UNCONSTRAINED,
    force_step,
    solve_core,
    sphere_core,
)
from sim.errors import ArmModelError
from sim.gate_prediction import FORCE_TOLERANCE, SETTLED_STEP_RAD, PathPrediction
from sim.magnetics.dipole import gamma
from sim.magnetics.dipole_kernel import linearization
from sim.params import Params

_AXES = {"RX": (1.0, 0.0, 0.0), "RY": (0.0, 1.0, 0.0), "RZ": (0.0, 0.0, 1.0)}


def arm_geometry(arm: ArmMagnet) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(joint placement rotations (n,3,3), translations (n,3), unit joint axes (n,3), the
    magnet frame's placement on the last joint as a 4×4) from the pinocchio model: a serial
    chain of n revolute joints (about x, y, z or any axis)."""
    model = arm.model
    n = arm.n_joints
    rot = np.zeros((n, 3, 3))
    trans = np.zeros((n, 3))
    axes = np.zeros((n, 3))
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise ArmModelError(arm.name, "the compiled kinematics need a serial chain")
        name = model.joints[i].shortname()
        if name == "JointModelRevoluteUnaligned":
            axes[i - 1] = model.joints[i].extract().axis
        elif name[-2:] in _AXES and name.startswith("JointModelR"):
            axes[i - 1] = _AXES[name[-2:]]
        else:
            raise ArmModelError(arm.name, f"joint {i} is {name}, not revolute")
        placement = model.jointPlacements[i]
        rot[i - 1] = placement.rotation
        trans[i - 1] = placement.translation
    frame = model.frames[arm.magnet_frame_id]
    if frame.parentJoint != n:
        raise ArmModelError(arm.name, "the magnet frame is not on the last joint")
    return rot, trans, axes, np.array(frame.placement.homogeneous)


@njit(cache=True)
def _mat3(a, b, out):
    """out = a b for 3×3 (explicit loops: numba's ``@`` calls BLAS, ≈ 1 µs per call)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@njit(cache=True)
def _axis_rotation(axis, angle, out):
    c, s = math.cos(angle), math.sin(angle)
    for i in range(3):
        for j in range(3):
            out[i, j] = 1.0 if i == j else 0.0
    if axis[0] == 1.0:
        out[1, 1], out[1, 2], out[2, 1], out[2, 2] = c, -s, s, c
    elif axis[1] == 1.0:
        out[0, 0], out[0, 2], out[2, 0], out[2, 2] = c, s, -s, c
    elif axis[2] == 1.0:
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, -s, s, c
    else:  # any unit axis (Rodrigues): c I + s [a]x + (1 − c) a aᵀ
        x, y, z = axis[0], axis[1], axis[2]
        k = 1.0 - c
        out[0, 0], out[0, 1], out[0, 2] = c + k * x * x, k * x * y - s * z, k * x * z + s * y
        out[1, 0], out[1, 1], out[1, 2] = k * x * y + s * z, c + k * y * y, k * y * z - s * x
        out[2, 0], out[2, 1], out[2, 2] = k * x * z - s * y, k * y * z + s * x, c + k * z * z


@njit(cache=True)
def _norm3(v):
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@njit(cache=True)
def _heading_step(c, w, max_step):
    """:func:`sim.controller.capsule_controller.heading_step`."""
    cos = min(1.0, max(-1.0, c[0] * w[0] + c[1] * w[1] + c[2] * w[2]))
    t = w - cos * c
    t_norm = _norm3(t)
    angle = math.atan2(t_norm, cos)
    if t_norm < 1e-12:
        if cos > 0:
            return np.zeros(3)
        helper = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t = np.cross(c, helper)
        t_norm = _norm3(t)
    return t * (min(angle, max_step) / t_norm)


@njit(cache=True)
def sym_eig3(G):
    """Eigenvalues (descending) and eigenvectors (columns) of a symmetric 3×3 matrix, by
    cyclic Jacobi rotations (converged to rounding in a few sweeps)."""
    a = G.copy()
    V = np.eye(3)
    for _ in range(30):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
        if off <= 1e-36 * scale or off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = a[p, q]
            if apq == 0.0:
                continue
            theta = (a[q, q] - a[p, p]) / (2.0 * apq)
            t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
            if theta < 0.0:
                t = -t
            c = 1.0 / math.sqrt(t * t + 1.0)
            sn = t * c
            for k in range(3):  # columns p, q of a J
                akp, akq = a[k, p], a[k, q]
                a[k, p] = c * akp - sn * akq
                a[k, q] = sn * akp + c * akq
            for k in range(3):  # rows p, q of Jᵀ (a J)
                apk, aqk = a[p, k], a[q, k]
                a[p, k] = c * apk - sn * aqk
                a[q, k] = sn * apk + c * aqk
            for k in range(3):
                vkp, vkq = V[k, p], V[k, q]
                V[k, p] = c * vkp - sn * vkq
                V[k, q] = sn * vkp + c * vkq
    vals = np.array([a[0, 0], a[1, 1], a[2, 2]])
    order = np.argsort(-vals)
    return vals[order], V[:, order]


@njit(cache=True)
def _bounded(v, r):
    norm_sq = 0.0
    for x in v:
        norm_sq += x * x
    if norm_sq > r * r:
        return v * (r / math.sqrt(norm_sq))
    return v


_EPS = float(np.finfo(np.float64).eps)


@njit(cache=True)
def _one_sided_jacobi(M):
    """(W, Q): W = M Q with orthogonal columns, Q orthogonal (Hestenes' one-sided Jacobi)."""
    W = M.copy()
    k = M.shape[1]
    Q = np.eye(k)
    for _ in range(40):
        rotated = False
        for p in range(k - 1):
            for q in range(p + 1, k):
                alpha = beta = gamma = 0.0
                for r in range(W.shape[0]):
                    alpha += W[r, p] * W[r, p]
                    beta += W[r, q] * W[r, q]
                    gamma += W[r, p] * W[r, q]
                if gamma == 0.0 or abs(gamma) <= _EPS * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = 1.0 / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                if zeta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                for r in range(W.shape[0]):
                    wp, wq = W[r, p], W[r, q]
                    W[r, p] = c * wp - sn * wq
                    W[r, q] = sn * wp + c * wq
                for r in range(k):
                    vp, vq = Q[r, p], Q[r, q]
                    Q[r, p] = c * vp - sn * vq
                    Q[r, q] = sn * vp + c * vq
        if not rotated:
            break
    return W, Q


#: Singular values below this fraction of the largest are not resolved by the eigenvalues of
#: a Gram matrix (their rounding is ≈ sqrt(eps)): such rare steps go to LAPACK's SVD.
RESOLVED = 1e-6


@njit(cache=True)
def _lapack(A, B, b, c, r, rank_rtol, damping):
    v, code, _, s = solve_core(A, B, b, c, r, rank_rtol, 0.0, damping)
    U, s2, Vt = np.linalg.svd(B, full_matrices=False)
    return v, code, s, U, np.ascontiguousarray(Vt)


@njit(cache=True)
def solve_small(A, B, b, c, r, rank_rtol, damping):
    """:func:`sim.controller.lsq_kernel.solve_core` for B of 3 rows and n ≥ 4 columns (the
    controller's case: one per joint), without LAPACK: B's SVD from the eigen-decomposition of B Bᵀ
    (:func:`sym_eig3`), null(B) completed by Gram–Schmidt, AN's SVD by one-sided Jacobi. The
    solution does not depend on the bases chosen; ``tests`` bind the two. When B nears a rank
    loss (σ below :data:`RESOLVED` of the largest) the step is LAPACK's, as in ``solve_core``.

    Returns (v, status, σ(B), U, V_p): the status codes of ``lsq_kernel``, B = U diag(σ) V_p.
    """
    n = B.shape[1]
    G = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(n):
                acc += B[i, k] * B[j, k]
            G[i, j] = acc
    lam_b, U = sym_eig3(G)
    s = np.empty(3)
    for i in range(3):
        s[i] = math.sqrt(max(lam_b[i], 0.0))
    Vp = np.zeros((3, n))
    for i in range(3):
        if s[i] > 0.0:
            for k in range(n):
                Vp[i, k] = (B[0, k] * U[0, i] + B[1, k] * U[1, i] + B[2, k] * U[2, i]) / s[i]
    if s[2] < RESOLVED * s[0]:
        return _lapack(A, B, b, c, r, rank_rtol, damping)
    uc = np.empty(3)
    for i in range(3):
        uc[i] = U[0, i] * c[0] + U[1, i] * c[1] + U[2, i] * c[2]
    rank_tol = rank_rtol * s[0]
    if s[2] <= rank_tol:  # breakdown (i): the force step over B's resolved directions
        count = 0
        while count < 3 and s[count] > rank_tol:
            count += 1
        return force_step(U, s, Vp, c, r, count), RANK_DEFICIENT, s, U, Vp
    z = uc / s
    v0_sq = z[0] * z[0] + z[1] * z[1] + z[2] * z[2]
    rho_sq = r * r - v0_sq
    if rho_sq < 0.0:  # breakdown (ii): the most force change within r
        return force_step(U, s, Vp, c, r, 3), INFEASIBLE_BALL, s, U, Vp
    # An orthonormal basis N (rows 3.. of ``basis``) of null(B): the projector I − V_pᵀV_p's
    # three columns of largest norm, orthonormalized by Gram–Schmidt (twice), in scalar loops.
    basis = np.zeros((n, n))
    proj = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            proj[i, j] = (1.0 if i == j else 0.0) - (
                Vp[0, i] * Vp[0, j] + Vp[1, i] * Vp[1, j] + Vp[2, i] * Vp[2, j]
            )
    order = np.argsort(-np.diag(proj).copy())
    for i in range(3):
        for k in range(n):
            basis[i, k] = Vp[i, k]
    for m in range(3, n):
        col = order[m - 3]
        for k in range(n):
            basis[m, k] = proj[k, col]
        for _ in range(2):
            for i in range(m):
                dot = 0.0
                for k in range(n):
                    dot += basis[i, k] * basis[m, k]
                for k in range(n):
                    basis[m, k] -= dot * basis[i, k]
        norm = 0.0
        for k in range(n):
            norm += basis[m, k] * basis[m, k]
        norm = math.sqrt(norm)
        for k in range(n):
            basis[m, k] /= norm
    kdim = n - 3
    # AN (3 × kdim) and d = b − A B⁺c.
    M = np.empty((3, kdim))
    d = b.copy()
    for i in range(3):
        for j in range(kdim):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * basis[3 + j, k]
            M[i, j] = acc
        for j in range(3):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * Vp[j, k]
            d[i] -= acc * z[j]
    # AN's SVD by one-sided Jacobi (Hestenes): the columns of W = AN·Q are orthogonal, their
    # norms are σ, and W's column i is σ_i times AN's left singular vector: g_i = W_iᵀd. Small
    # σ keep their relative accuracy (no Gram matrix), so the cut is LAPACK's.
    W, Q = _one_sided_jacobi(M)
    sig = np.empty(kdim)
    for i in range(kdim):
        sig[i] = math.sqrt(W[0, i] * W[0, i] + W[1, i] * W[1, i] + W[2, i] * W[2, i])
    order = np.argsort(-sig)
    sig, W, Q = sig[order], W[:, order], Q[:, order]
    cut = 3.0 * _EPS * sig[0]
    lam = np.full(kdim, damping)
    g = np.zeros(kdim)
    y_free = np.zeros(kdim)
    for i in range(kdim):
        if sig[i] > cut:
            lam[i] += sig[i] * sig[i]
            g[i] = W[0, i] * d[0] + W[1, i] * d[1] + W[2, i] * d[2]
            y_free[i] = g[i] / lam[i]
    if np.dot(y_free, y_free) <= rho_sq:
        y, status = y_free, UNCONSTRAINED
    else:
        y, _ = sphere_core(lam, g, math.sqrt(rho_sq), 0.0, False)
        status = TRUST_REGION
    v = np.empty(n)
    for k in range(n):
        v[k] = z[0] * Vp[0, k] + z[1] * Vp[1, k] + z[2] * Vp[2, k]
    for j in range(kdim):
        kj = 0.0
        for i in range(kdim):
            kj += Q[j, i] * y[i]
        for k in range(n):
            v[k] += kj * basis[3 + j, k]
    return _bounded(v, r), status, s, U, Vp


class Kernels(NamedTuple):
    """The compiled kinematics, joint step and prediction loop for one number of joints."""

    pose_jacobian: Callable
    joint_step: Callable
    predict: Callable


@functools.cache
def kernels(n_joints: int) -> Kernels:
    """The kernels for an arm of ``n_joints``, compiled (or loaded from numba's cache) once per
    n. n is a constant to the compiler (a closure variable): its loops over the joints then
    unroll, which makes a prediction ≈ 1.7× faster for n = 6 than a run-time n."""
    n = int(n_joints)

    def pose_jacobian(rot, trans, axes, frame, q):
        """(magnet centre (3,), magnet rotation (3,3), J (6,n)): forward kinematics and the
        magnet frame's Jacobian in LOCAL_WORLD_ALIGNED (rows ṗ_a, ω_a), as pinocchio's."""
        R = np.eye(3)
        tmp = np.empty((3, 3))
        turn = np.empty((3, 3))
        t = np.zeros(3)
        origins = np.empty((n, 3))
        z = np.empty((n, 3))
        for i in range(n):
            for r in range(3):
                t[r] += R[r, 0] * trans[i, 0] + R[r, 1] * trans[i, 1] + R[r, 2] * trans[i, 2]
            _mat3(R, rot[i], tmp)
            for r in range(3):
                origins[i, r] = t[r]
                z[i, r] = tmp[r, 0] * axes[i, 0] + tmp[r, 1] * axes[i, 1] + tmp[r, 2] * axes[i, 2]
            _axis_rotation(axes[i], q[i], turn)
            _mat3(tmp, turn, R)
        p_a = np.empty(3)
        for r in range(3):
            p_a[r] = t[r] + R[r, 0] * frame[0, 3] + R[r, 1] * frame[1, 3] + R[r, 2] * frame[2, 3]
        R_a = np.empty((3, 3))
        _mat3(R, frame[:3, :3], R_a)
        jac = np.empty((6, n))
        for i in range(n):
            d0, d1, d2 = p_a[0] - origins[i, 0], p_a[1] - origins[i, 1], p_a[2] - origins[i, 2]
            z0, z1, z2 = z[i, 0], z[i, 1], z[i, 2]
            jac[0, i] = z1 * d2 - z2 * d1
            jac[1, i] = z2 * d0 - z0 * d2
            jac[2, i] = z0 * d1 - z1 * d0
            jac[3, i], jac[4, i], jac[5, i] = z0, z1, z2
        return p_a, R_a, jac

    def joint_step(j_fa, scale, delta_f, delta_h, cols, r_step, damping):
        """:func:`sim.controller.capsule_controller.constrained_joint_step`: (δq, σ(B))."""
        a = np.empty((3, n))
        b = np.empty((3, n))
        for i in range(3):
            for j in range(n):
                a[i, j] = j_fa[3 + i, j] * cols[j]
                b[i, j] = j_fa[i, j] * (scale * cols[j])
        c = delta_f * scale
        v, _, s, _, _ = solve_small(a, b, delta_h, c, r_step, RANK_RTOL, damping)
        return v * cols, s

    pose_jacobian = _compile_for(pose_jacobian, n)
    joint_step = _compile_for(joint_step, n)
    # The loop finds the two kernels among its globals, not in closure cells (see
    # :func:`_predict_source`): then numba's cache serves it to every later process.
    source = _predict_source(n)
    scope = dict(source.__globals__, pose_jacobian=pose_jacobian, joint_step=joint_step)
    loop = types.FunctionType(
        source.__code__, scope, source.__name__, source.__defaults__, source.__closure__
    )
    loop.__qualname__ = source.__qualname__
    return Kernels(pose_jacobian, joint_step, _compile_for(loop, n))


def _compile_for(fn: Callable, n: int) -> Callable:
    """``fn`` compiled with numba's cache under a name of its own for ``n`` joints.

    Why the name: numba files a function's cached versions under its qualified name, and two
    processes that compile two versions of one name at the same time (the warm-up compiles the
    6- and 7-joint kernels side by side) both number their data file 1, so one overwrites the
    other while the index points at it: a 7-joint arm then ran the 6-joint loop ("unable to
    broadcast"). Each n in its own files cannot collide."""
    fn.__qualname__ = f"{fn.__qualname__}_{n}joints"
    return njit(cache=True)(fn)


def _predict_source(n: int) -> Callable:
    """The prediction loop for ``n`` joints as a plain function, which :func:`kernels`
    compiles. It names ``pose_jacobian`` and ``joint_step`` as globals (it is defined apart from
    them), and :func:`kernels` gives it a globals mapping of its own holding the ``n`` joint
    ones. Why not a closure over them: numba's cache keys a closure on its cells' pickled
    contents, and a compiled function pickles with an id drawn afresh in each process, so a loop
    whose cells held them missed the cache in every new process (each backend start compiled it
    again: 40–100 s on 2 cores). Its only cell is ``n``."""

    def predict(
        rot, trans, axes, frame, gamma_n_m4, weight_n, q0, p0, target, heading,
        gains, w_inv, q_lo, q_hi, dq_cap, max_ticks,
    ):  # fmt: skip
        """The loop of :func:`sim.gate.predict_path`.

            ``gains``: (kp, max_error, max_force, max_force_change, max_heading_step, r_step,
            damping, reach, unweighted). Returns (q_path, p_path, m_path, n, scalars): the magnet
        centre at each configuration of the way in ``m_path``, and scalars
            (f_err, h_err, w_end, w_min, w_start, p_norm, p_min).
        """
        kp, max_error, max_force, max_df, max_dh, r_step, damping, reach, unweighted = gains
        tol_f = FORCE_TOLERANCE * weight_n
        gap0 = target - p0
        total = max_ticks + int(math.ceil(_norm3(gap0) / reach))
        q_path = np.empty((total + 1, n))
        p_path = np.empty((total + 1, 3))
        m_path = np.empty((total + 1, 3))
        q = q0.copy()
        p = p0.copy()
        q_path[0] = q
        p_path[0] = p
        w_min = math.inf
        p_min = math.inf
        w_start = math.nan
        settled = 0
        signs = np.array([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0])
        for tick in range(total + 1):
            p_a, R_a, jr = pose_jacobian(rot, trans, axes, frame, q)  # noqa: F821 (kernels)
            m_path[tick] = p_a
            m = R_a[:, 2].copy()
            j_a = jr.copy()
            for i in range(n):  # the dipole rows: ω × m̂
                w0, w1, w2 = jr[3, i], jr[4, i], jr[5, i]
                j_a[3, i] = w1 * m[2] - w2 * m[1]
                j_a[4, i] = w2 * m[0] - w0 * m[2]
                j_a[5, i] = w0 * m[1] - w1 * m[0]
            rel = p - p_a
            j_f, f_m, h_hat = linearization(rel[0], rel[1], rel[2], m[0], m[1], m[2], gamma_n_m4)
            j_fa = np.empty((6, n))
            for i in range(6):
                for j in range(n):
                    acc = 0.0
                    for m_ in range(6):
                        acc += j_f[i, m_] * signs[m_] * j_a[m_, j]
                    j_fa[i, j] = acc
            f_m_norm = _norm3(f_m)
            force = f_m.copy()
            force[2] -= weight_n
            f_err = _norm3(force)
            gap = target - p
            gap_norm = _norm3(gap)
            e_p = gap * (max_error / gap_norm) if gap_norm > max_error else gap
            f_wanted = kp * e_p
            fw_norm = _norm3(f_wanted)
            if fw_norm > max_force:
                f_wanted = f_wanted * (max_force / fw_norm)
            delta_f = f_wanted - force
            df_norm = _norm3(delta_f)
            if df_norm > max_df:
                delta_f = delta_f * (max_df / df_norm)
            delta_h = _heading_step(h_hat, heading, max_dh)
            scale = 1.0 / f_m_norm
            dq, s = joint_step(j_fa, scale, delta_f, delta_h, w_inv, r_step, damping)  # noqa: F821
            if unweighted > 0.5:
                w = s[0] * s[1] * s[2]
            else:  # w on the unweighted B: sqrt(det(B Bᵀ))
                G = np.empty((3, 3))
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for m_ in range(n):
                            acc += j_fa[i, m_] * j_fa[j, m_]
                        G[i, j] = acc * scale * scale
                det = (
                    G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
                    - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
                    + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0])
                )
                w = math.sqrt(max(det, 0.0))
            # Joint locking (the controller's _limit), then the speed caps.
            any_cross = False
            locked = np.zeros(n)
            for i in range(n):
                qi = q[i] + dq[i]
                if (qi < q_lo[i] and dq[i] < 0.0) or (qi > q_hi[i] and dq[i] > 0.0):
                    locked[i] = 1.0
                    any_cross = True
            if any_cross:
                dq, _ = joint_step(j_fa, scale, delta_f, delta_h, w_inv * (1.0 - locked), r_step,  # noqa: F821
                                    damping)  # fmt: skip
                for i in range(n):
                    lo = min(q_lo[i], q[i])
                    hi = max(q_hi[i], q[i])
                    dq[i] = min(max(q[i] + dq[i], lo), hi) - q[i]
            ratio = 0.0
            for i in range(n):
                ratio = max(ratio, abs(dq[i]) / dq_cap[i])
            if ratio > 1.0:
                dq = dq / ratio
            if tick == 0:
                w_start = w
            w_min = min(w_min, w)
            p_norm = _norm3(rel)
            p_min = min(p_min, p_norm)
            dq_max = 0.0
            for i in range(n):
                dq_max = max(dq_max, abs(dq[i]))
            if gap_norm == 0.0 and f_err < tol_f and dq_max < SETTLED_STEP_RAD:
                settled += 1
            else:
                settled = 0
            if settled >= 2 or tick == total:
                cos = h_hat[0] * heading[0] + h_hat[1] * heading[1] + h_hat[2] * heading[2]
                h_err = math.acos(min(1.0, max(-1.0, cos)))
                scalars = np.array([f_err, h_err, w, w_min, w_start, p_norm, p_min])
                return q_path, p_path, m_path, tick, scalars
            q = q + dq
            p = target.copy() if gap_norm <= reach else p + gap * (reach / gap_norm)
            q_path[tick + 1] = q
            p_path[tick + 1] = p
        return q_path, p_path, m_path, total, np.full(7, math.nan)  # not reached

    return predict


def arm_pose_jacobian(rot, trans, axes, frame, q):
    """(magnet centre (3,), magnet rotation (3,3), J (6,n)) at ``q`` (n = its length): forward
    kinematics and the magnet frame's Jacobian in LOCAL_WORLD_ALIGNED, as pinocchio's."""
    return kernels(q.shape[0]).pose_jacobian(rot, trans, axes, frame, q)


class CompiledPredictor:
    """:func:`sim.gate.predict_path` through the loop of :func:`kernels` (same arguments)."""

    def __init__(self, arm: ArmMagnet, params: Params) -> None:
        self.geometry = arm_geometry(arm)
        self.gamma_n_m4 = gamma(
            params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
        )
        self.weight_n = params.capsule.apparent_weight_n

    def predict_path(
        self,
        controller,
        q_rad: np.ndarray,
        capsule_m: np.ndarray,
        target_m: np.ndarray,
        heading: np.ndarray,
        *,
        capsule_speed_m_s: float,
        max_ticks: int,
    ) -> PathPrediction:
        cfg = controller.config
        w_inv, q_lo, q_hi, dq_cap = controller.step_limits()
        gains = np.array(
            [
                cfg.kp_n_m,
                cfg.max_error_m,
                cfg.max_force_n,
                cfg.max_force_change_n,
                cfg.max_heading_step_rad,
                cfg.r_step_rad,
                cfg.heading_damping,
                capsule_speed_m_s * cfg.period_s,
                1.0 if bool(np.all(w_inv == 1.0)) else 0.0,
            ]
        )
        rot, trans, axes, frame = self.geometry
        q_path, p_path, m_path, n, sc = kernels(len(q_rad)).predict(
            rot, trans, axes, frame, self.gamma_n_m4, self.weight_n,
            np.array(q_rad, dtype=np.float64), np.array(capsule_m, dtype=np.float64),
            np.array(target_m, dtype=np.float64), np.array(heading, dtype=np.float64),
            gains, w_inv, q_lo, q_hi, dq_cap, int(max_ticks),
        )  # fmt: skip
        f_err, h_err, w, w_min, w_start, p_norm, p_min = sc.tolist()
        return PathPrediction.of_way(
            q_path[: n + 1],
            p_path[: n + 1],
            m_path[: n + 1],
            force_tolerance_n=FORCE_TOLERANCE * self.weight_n,
            force_error_n=f_err,
            heading_error_rad=h_err,
            w=w,
            w_min_along=w_min,
            w_start=w_start,
            p_norm_m=p_norm,
            p_norm_min_m=p_min,
        )
