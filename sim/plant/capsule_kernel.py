"""The plant's integration step, compiled: the physics of :mod:`sim.plant.capsule`, one substep at
a time.

Everything here is scalar arithmetic compiled by numba (``cache=True``: compiled once per
machine, then loaded from ``__pycache__``). The plant steps at ≥ 1 kHz and, in CPython, this
scalar arithmetic would cost tens of times what it costs compiled, which is what lets a
simulation run many times faster than real time (the bench's ``sim_realtime_factor``).
:mod:`sim.plant.capsule` documents the model and the scheme; the comments here say which part
of it a block implements.

Data layout (float64 arrays, built by :class:`sim.plant.capsule.CapsulePlant`):

* state ``s`` (13,): position [m], velocity [m/s] (world), quaternion (w, x, y, z) world from
  body, angular velocity [rad/s] (body frame). Body +z = the capsule's principal axis.
* ``body`` (:data:`BODY_FIELDS`,): the :class:`sim.plant.body_model.CapsuleBody` constants.
* ``grid`` (nx, ny, nz): the walls' signed distance [m] at grid nodes, negative in the free
  space (:class:`sim.anatomy.sdf.DistanceGrid`: the tank's box or the stomach's mesh).
* ``wall`` (:data:`WALL_FIELDS`,): the grid's origin (3) [m], 1/spacing [1/m], node counts (3),
  then contact slop [m], Baumgarte β, Coulomb friction coefficient μ.
* ``ext`` (6,): external force [N] and torque [N·m] about the centre, world frame, held over the
  call (pushes and disturbances; zero in normal operation).
* ``sources`` (k, 6): point dipoles (position [m], moment [A·m²]) whose field the capsule feels
  (the actuator, then any induced dipoles of the DISTORTED model); k = 0 for no magnet.
* ``last`` (21,): world-frame parts of the last substep: magnetic force, magnetic torque,
  external force, drag force, drag torque, contact force, contact torque.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.anatomy.sdf import grid_lookup
from sim.magnetics.dipole import MU0

#: ω_n·dt per substep at most (stability of the explicit magnetic stiffness needs < 2).
MAX_OMEGA_DT = 0.3
MAX_SUBSTEPS = 200
#: Contact solver sweeps (projected Gauss–Seidel) when more than one contact is active.
CONTACT_ITERATIONS = 12
#: Points along the capsule's segment tested against the walls (ends included). Between two
#: of them the swept spheres' union dips by r − √(r² − (Δ/2)²) ≈ 0.25 mm (r = 5.5 mm,
#: Δ = 3.25 mm): a wall ridge narrower than that could press that far in.
SEGMENT_SAMPLES = 5
#: Position-guard passes (each moves the capsule out along the worst point's wall normal).
GUARD_PASSES = 4
#: Order of the ``wall`` array.
WALL_FIELDS = (
    "origin_x_m",
    "origin_y_m",
    "origin_z_m",
    "inverse_spacing_1_m",
    "nodes_x",
    "nodes_y",
    "nodes_z",
    "contact_slop_m",
    "contact_baumgarte",
    "friction_coefficient",
)

#: Order of the constants in the ``body`` array (names of :class:`CapsuleBody` fields).
BODY_FIELDS = (
    "moment_a_m2",
    "mass_transverse_kg",
    "mass_axial_kg",
    "inertia_transverse_kg_m2",
    "inertia_axial_kg_m2",
    "apparent_weight_n",
    "drag_linear_transverse",
    "drag_quadratic_transverse",
    "drag_linear_axial",
    "drag_quadratic_axial",
    "rot_drag_linear_transverse",
    "rot_drag_quadratic_transverse",
    "rot_drag_linear_axial",
    "rot_boundary_layer_gain_s05",
    "segment_half_length_m",
    "radius_m",
)

_INV_4PI = 1.0 / (4.0 * math.pi)
_K_FORCE = 3.0 * MU0 / (4.0 * math.pi)
_MIN_R2 = 1e-24  # (1 µm)²: closer to a source than this, the point-dipole sum is refused


def body_vector(body: object) -> np.ndarray:
    """The ``body`` array of a :class:`sim.plant.body_model.CapsuleBody`."""
    return np.array([float(getattr(body, name)) for name in BODY_FIELDS])


@njit(cache=True)
def dipole_sum(sources, px, py, pz, mx, my, mz):
    """H [A/m] at (px, py, pz) of all ``sources`` and the force [N] on moment m there (eq. 6).

    Returns ``(fx, fy, fz, hx, hy, hz, ok)``; ``ok`` is False when the point sits on a source.
    """
    hx = hy = hz = fx = fy = fz = 0.0
    for i in range(sources.shape[0]):
        rx, ry, rz = px - sources[i, 0], py - sources[i, 1], pz - sources[i, 2]
        ax, ay, az = sources[i, 3], sources[i, 4], sources[i, 5]
        r2 = rx * rx + ry * ry + rz * rz
        if not r2 >= _MIN_R2:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False
        inv_r = 1.0 / math.sqrt(r2)
        x, y, z = rx * inv_r, ry * inv_r, rz * inv_r
        inv_r3 = inv_r * inv_r * inv_r
        k = _INV_4PI * inv_r3
        ca = ax * x + ay * y + az * z
        cc = mx * x + my * y + mz * z
        kf = _K_FORCE * inv_r3 * inv_r
        s = ax * mx + ay * my + az * mz - 5.0 * ca * cc
        hx += k * (3.0 * ca * x - ax)
        hy += k * (3.0 * ca * y - ay)
        hz += k * (3.0 * ca * z - az)
        fx += kf * (ax * cc + mx * ca + s * x)
        fy += kf * (ay * cc + my * ca + s * y)
        fz += kf * (az * cc + mz * ca + s * z)
    return fx, fy, fz, hx, hy, hz, True


@njit(cache=True)
def principal_axis(s):
    """Body +z in the world frame for the state's quaternion."""
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    return 2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)


@njit(cache=True)
def substep_count(omega2, dt):
    """Substeps of a step of ``dt`` [s] so that ω_n·dt_sub ≤ :data:`MAX_OMEGA_DT` (at most
    :data:`MAX_SUBSTEPS`), ω_n² [1/s²] the previous substep's estimate."""
    if omega2 * dt * dt > MAX_OMEGA_DT * MAX_OMEGA_DT:
        return min(MAX_SUBSTEPS, math.ceil(math.sqrt(omega2) * dt / MAX_OMEGA_DT))
    return 1


@njit(cache=True)
def advance(s, sources, ext, body, grid, wall, dt, n_steps, omega2, last):
    """``n_steps`` steps of ``dt`` [s] under the point-dipole ``sources``; returns ω_n² [1/s²].

    Each step is split into substeps so that ω_n·dt_sub ≤ :data:`MAX_OMEGA_DT`, ω_n² taken
    from the previous substep's field (``omega2`` in, the last estimate out). ``s`` and ``last``
    are updated in place. Returns −1 if the capsule reached a source (not possible inside the
    tank; the caller raises).
    """
    mc = body[0]
    w = np.zeros(9)
    has_magnet = sources.shape[0] > 0
    pa = sources[0, 0:3].copy() if has_magnet else np.zeros(3)  # the actuator comes first
    for _ in range(n_steps):
        n_sub = substep_count(omega2, dt)
        h = dt / n_sub
        for _ in range(n_sub):
            if has_magnet:
                ux, uy, uz = principal_axis(s)
                mx, my, mz = mc * ux, mc * uy, mc * uz
                fx, fy, fz, hx, hy, hz, ok = dipole_sum(sources, s[0], s[1], s[2], mx, my, mz)
                if not ok:
                    return -1.0
                w[0], w[1], w[2] = fx, fy, fz
                w[3] = MU0 * (my * hz - mz * hy)
                w[4] = MU0 * (mz * hx - mx * hz)
                w[5] = MU0 * (mx * hy - my * hx)
                w[6], w[7], w[8] = hx, hy, hz
            omega2 = substep(s, w, has_magnet, pa, ext, body, grid, wall, h, last)
    return omega2


@njit(cache=True)
def substep(s, w, has_magnet, pa, ext, body, grid, wall, dt, last):
    """Advance ``s`` by ``dt`` [s] under the magnetic wrench ``w`` = (f [N], τ [N·m], H [A/m]).

    Implicit drag, contacts, motion, the position guard (the :mod:`sim.plant.capsule` scheme).
    ``pa``:
    the actuator's centre [m], for the stiffness estimate. Returns ω_n² for the next step's
    substep count; writes the parts of this substep's wrench into ``last``.
    """
    mc, mt, ma, jt, ja, weight = body[0], body[1], body[2], body[3], body[4], body[5]
    px, py, pz, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5]
    qw, qx, qy, qz, wx, wy, wz = s[6], s[7], s[8], s[9], s[10], s[11], s[12]
    # Rotation matrix R (world from body); its columns are the body axes in the world.
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    sx, sy, sz = qw * qx, qw * qy, qw * qz
    r00, r01, r02 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - sz), 2.0 * (xz + sy)
    r10, r11, r12 = 2.0 * (xy + sz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - sx)
    r20, r21, r22 = 2.0 * (xz - sy), 2.0 * (yz + sx), 1.0 - 2.0 * (xx + yy)

    fmx, fmy, fmz, tmx, tmy, tmz = w[0], w[1], w[2], w[3], w[4], w[5]
    rot_lin = body[10]
    omega2 = 0.0
    if has_magnet:
        hx, hy, hz = w[6], w[7], w[8]
        # Stiffness estimate for the next step's substep count (sim.plant docstring).
        dist = math.sqrt((px - pa[0]) ** 2 + (py - pa[1]) ** 2 + (pz - pa[2]) ** 2)
        k_rot = MU0 * mc * math.sqrt(hx * hx + hy * hy + hz * hz) / jt
        k_tr = 4.0 * math.sqrt(fmx * fmx + fmy * fmy + fmz * fmz) / (dist * ma)
        omega2 = k_rot if k_rot > k_tr else k_tr
        # Oscillatory viscous layer at the rocking frequency √k_rot (sim.plant_model).
        rot_lin *= 1.0 + body[13] * k_rot**0.25
    ex, ey, ez = ext[0], ext[1], ext[2]
    fx, fy, fz = fmx + ex, fmy + ey, fmz + ez - weight

    # Body-frame force, torque, velocity.
    fbx = r00 * fx + r10 * fy + r20 * fz
    fby = r01 * fx + r11 * fy + r21 * fz
    fbz = r02 * fx + r12 * fy + r22 * fz
    # Magnetic plus external torque (the external part is exactly zero in normal operation).
    ttx, tty, ttz = tmx + ext[3], tmy + ext[4], tmz + ext[5]
    tbx = r00 * ttx + r10 * tty + r20 * ttz
    tby = r01 * ttx + r11 * tty + r21 * ttz
    tbz = r02 * ttx + r12 * tty + r22 * ttz
    vbx = r00 * vx + r10 * vy + r20 * vz
    vby = r01 * vx + r11 * vy + r21 * vz
    vbz = r02 * vx + r12 * vy + r22 * vz

    pbx, pby, pbz = mt * vbx, mt * vby, ma * vbz
    lx, ly, lz = jt * wx, jt * wy, ja * wz

    # Rotation: J ω̇ = τ − ω × L − v × P; drag implicit (per axis, lagged |ω⊥|).
    rx = tbx - (wy * lz - wz * ly) - (vby * pbz - vbz * pby)
    ry = tby - (wz * lx - wx * lz) - (vbz * pbx - vbx * pbz)
    rz = tbz - (wx * ly - wy * lx) - (vbx * pby - vby * pbx)
    c_rt = rot_lin + body[11] * math.sqrt(wx * wx + wy * wy)
    c_ra = body[12]
    nwx = (wx + dt * rx / jt) / (1.0 + dt * c_rt / jt)
    nwy = (wy + dt * ry / jt) / (1.0 + dt * c_rt / jt)
    nwz = (wz + dt * rz / ja) / (1.0 + dt * c_ra / ja)

    # Translation: body components of the world acceleration, M⁻¹(F − ω × P) + ω × v.
    acx = (fbx - (wy * pbz - wz * pby)) / mt + (wy * vbz - wz * vby)
    acy = (fby - (wz * pbx - wx * pbz)) / mt + (wz * vbx - wx * vbz)
    acz = (fbz - (wx * pby - wy * pbx)) / ma + (wx * vby - wy * vbx)
    c_t = body[6] + body[7] * math.sqrt(vbx * vbx + vby * vby)
    c_a = body[8] + body[9] * abs(vbz)
    nvx = (vbx + dt * acx) / (1.0 + dt * c_t / mt)
    nvy = (vby + dt * acy) / (1.0 + dt * c_t / mt)
    nvz = (vbz + dt * acz) / (1.0 + dt * c_a / ma)
    # Drag force at the new velocity (what the implicit step applied), body frame.
    dbx, dby, dbz = -c_t * nvx, -c_t * nvy, -c_a * nvz
    dtx, dty, dtz = -c_rt * nwx, -c_rt * nwy, -c_ra * nwz

    # Contacts: sequential impulses at points along the segment, against the walls' distance
    # field (normal response and Coulomb friction); only when the centre is within reach.
    hl, rad, slop = body[14], body[15], wall[7]
    speed = math.sqrt(nvx * nvx + nvy * nvy + nvz * nvz)
    spin = math.sqrt(nwx * nwx + nwy * nwy + nwz * nwz)
    reach = rad + hl + slop + 2.0 * dt * (speed + (hl + rad) * spin)
    cfx = cfy = cfz = ctx = cty = ctz = 0.0
    if -grid_lookup(grid, wall, px, py, pz)[0] < reach:
        rows = np.array([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]])
        nvx, nvy, nvz, nwx, nwy, nwz, cfx, cfy, cfz, ctx, cty, ctz = _contacts(
            body, grid, wall, dt, px, py, pz, rows, nvx, nvy, nvz, nwx, nwy, nwz
        )

    # Back to the world frame, then move: p += dt v, q ← q ⊗ exp(ω_b dt / 2).
    vx = r00 * nvx + r01 * nvy + r02 * nvz
    vy = r10 * nvx + r11 * nvy + r12 * nvz
    vz = r20 * nvx + r21 * nvy + r22 * nvz
    px += dt * vx
    py += dt * vy
    pz += dt * vz
    w_norm = math.sqrt(nwx * nwx + nwy * nwy + nwz * nwz)
    if w_norm > 0.0:
        half = 0.5 * w_norm * dt
        sn = math.sin(half) / w_norm
        dw, dx, dy, dz = math.cos(half), nwx * sn, nwy * sn, nwz * sn
        qw, qx, qy, qz = (
            qw * dw - qx * dx - qy * dy - qz * dz,
            qw * dx + qx * dw + qy * dz - qz * dy,
            qw * dy - qx * dz + qy * dw + qz * dx,
            qw * dz + qx * dy - qy * dx + qz * dw,
        )
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n

    # Position guard: whatever happened above, no tested point ends within the capsule's
    # radius of the wall (moved out along the worst point's normal, the velocity into it dropped).
    s[6], s[7], s[8], s[9] = qw, qx, qy, qz
    s[10], s[11], s[12] = nwx, nwy, nwz
    s[0], s[1], s[2], s[3], s[4], s[5] = px, py, pz, vx, vy, vz
    ux, uy, uz = principal_axis(s)
    for _ in range(GUARD_PASSES):
        worst, nx, ny, nz = 0.0, 0.0, 0.0, 0.0
        for i in range(SEGMENT_SAMPLES):
            zb = hl * (2.0 * i / (SEGMENT_SAMPLES - 1) - 1.0)
            d, gx, gy, gz = grid_lookup(grid, wall, s[0] + zb * ux, s[1] + zb * uy, s[2] + zb * uz)
            gap = -d - rad
            if gap < worst:
                g = math.sqrt(gx * gx + gy * gy + gz * gz)
                if g > 0.0:
                    worst, nx, ny, nz = gap, -gx / g, -gy / g, -gz / g
        if worst >= 0.0:
            break
        s[0] -= worst * nx
        s[1] -= worst * ny
        s[2] -= worst * nz
        vn = s[3] * nx + s[4] * ny + s[5] * nz
        if vn < 0.0:
            s[3] -= vn * nx
            s[4] -= vn * ny
            s[5] -= vn * nz

    last[0], last[1], last[2] = fmx, fmy, fmz
    last[3], last[4], last[5] = tmx, tmy, tmz
    last[6], last[7], last[8] = ex, ey, ez
    last[9] = r00 * dbx + r01 * dby + r02 * dbz
    last[10] = r10 * dbx + r11 * dby + r12 * dbz
    last[11] = r20 * dbx + r21 * dby + r22 * dbz
    last[12] = r00 * dtx + r01 * dty + r02 * dtz
    last[13] = r10 * dtx + r11 * dty + r12 * dtz
    last[14] = r20 * dtx + r21 * dty + r22 * dtz
    last[15] = r00 * cfx + r01 * cfy + r02 * cfz
    last[16] = r10 * cfx + r11 * cfy + r12 * cfz
    last[17] = r20 * cfx + r21 * cfy + r22 * cfz
    last[18] = r00 * ctx + r01 * cty + r02 * ctz
    last[19] = r10 * ctx + r11 * cty + r12 * ctz
    last[20] = r20 * ctx + r21 * cty + r22 * ctz
    return omega2


@njit(cache=True)
def _contacts(body, grid, wall, dt, px, py, pz, rows, nvx, nvy, nvz, nwx, nwy, nwz):
    """Velocity-level non-penetration and friction with the walls near the capsule (body frame).

    At each of :data:`SEGMENT_SAMPLES` points along the segment (body (0, 0, z)), the walls'
    distance d and gradient give the gap g = −d − rad and the inward normal n = −∇d/‖∇d‖. A
    contact is kept if the point would come within ``slop`` this step; its target normal
    velocity is −g/dt for g > 0 (speculative: close the gap, no more) and a Baumgarte push
    β (−g − slop)/dt out of a penetration. Projected Gauss–Seidel on the accumulated impulses
    (Catto's sequential impulses): normal λ ≥ 0 with K = n·M⁻¹n + (r×n)·J⁻¹(r×n), then the
    tangential impulse of the contact point (r = (0, 0, z) − rad n) towards zero slip, clamped
    to Coulomb's disc ‖λ_t‖ ≤ μ λ. Returns the new velocities and the contact force and torque
    (impulse/dt, body frame).
    """
    mt, ma, jt, ja = body[1], body[2], body[3], body[4]
    hl, rad = body[14], body[15]
    slop, beta, mu = wall[7], wall[8], wall[9]
    # Columns: n_b (3), r × n (2: its z part is 0), target, 1/K, λ, t1 (3), t2 (3), r × t1 (3),
    # r × t2 (3), 1/K_t1, 1/K_t2, λ_t1, λ_t2.
    contacts = np.empty((SEGMENT_SAMPLES, 24))
    count = 0
    ux, uy, uz = rows[0, 2], rows[1, 2], rows[2, 2]
    for i in range(SEGMENT_SAMPLES):
        zb = hl * (2.0 * i / (SEGMENT_SAMPLES - 1) - 1.0)
        d, gx, gy, gz = grid_lookup(grid, wall, px + zb * ux, py + zb * uy, pz + zb * uz)
        g = math.sqrt(gx * gx + gy * gy + gz * gz)
        if g == 0.0:
            continue
        gap = -d - rad
        nx, ny, nz = -gx / g, -gy / g, -gz / g
        nbx = rows[0, 0] * nx + rows[1, 0] * ny + rows[2, 0] * nz
        nby = rows[0, 1] * nx + rows[1, 1] * ny + rows[2, 1] * nz
        nbz = rows[0, 2] * nx + rows[1, 2] * ny + rows[2, 2] * nz
        rnx, rny = -zb * nby, zb * nbx
        vn = nbx * nvx + nby * nvy + nbz * nvz + nwx * rnx + nwy * rny
        if gap + dt * vn > slop:
            continue
        c = contacts[count]
        c[0], c[1], c[2], c[3], c[4] = nbx, nby, nbz, rnx, rny
        c[5] = -gap / dt if gap > 0.0 else beta * max(-gap - slop, 0.0) / dt
        c[6] = 1.0 / ((nbx * nbx + nby * nby) / mt + nbz * nbz / ma + (rnx * rnx + rny * rny) / jt)
        c[7] = 0.0
        # Tangent basis ⊥ n, and r × t for the contact point on the capsule's surface.
        if abs(nbz) < 0.9:
            ax, ay, az = 0.0, 0.0, 1.0
        else:
            ax, ay, az = 1.0, 0.0, 0.0
        t1x, t1y, t1z = _unit_cross(nbx, nby, nbz, ax, ay, az)
        t2x, t2y, t2z = nby * t1z - nbz * t1y, nbz * t1x - nbx * t1z, nbx * t1y - nby * t1x
        rx, ry, rz = -rad * nbx, -rad * nby, zb - rad * nbz
        _tangent_row(c, 0, t1x, t1y, t1z, rx, ry, rz, body)
        _tangent_row(c, 1, t2x, t2y, t2z, rx, ry, rz, body)
        c[22], c[23] = 0.0, 0.0
        count += 1
    for _ in range(CONTACT_ITERATIONS if count > 1 else 1):
        for i in range(count):
            c = contacts[i]
            nbx, nby, nbz, rnx, rny, lam = c[0], c[1], c[2], c[3], c[4], c[7]
            vn = nbx * nvx + nby * nvy + nbz * nvz + nwx * rnx + nwy * rny
            new = lam + (c[5] - vn) * c[6]
            if new < 0.0:
                new = 0.0
            dl = new - lam
            c[7] = new
            nvx += nbx * dl / mt
            nvy += nby * dl / mt
            nvz += nbz * dl / ma
            nwx += rnx * dl / jt
            nwy += rny * dl / jt
            if mu <= 0.0:
                continue
            # Friction: each tangent towards zero slip, then the pair clamped to μ λ.
            old1, old2 = c[22], c[23]
            new1, new2 = old1, old2
            for k in range(2):
                base, rb = 8 + 3 * k, 14 + 3 * k
                vt = (
                    c[base] * nvx
                    + c[base + 1] * nvy
                    + c[base + 2] * nvz
                    + c[rb] * nwx
                    + c[rb + 1] * nwy
                    + c[rb + 2] * nwz
                )
                if k == 0:
                    new1 = old1 - vt * c[20]
                else:
                    new2 = old2 - vt * c[21]
            limit = mu * c[7]
            norm = math.sqrt(new1 * new1 + new2 * new2)
            if norm > limit:
                scale = limit / norm if norm > 0.0 else 0.0
                new1, new2 = new1 * scale, new2 * scale
            for k in range(2):
                dl = (new1 - old1) if k == 0 else (new2 - old2)
                base, rb = 8 + 3 * k, 14 + 3 * k
                nvx += c[base] * dl / mt
                nvy += c[base + 1] * dl / mt
                nvz += c[base + 2] * dl / ma
                nwx += c[rb] * dl / jt
                nwy += c[rb + 1] * dl / jt
                nwz += c[rb + 2] * dl / ja
            c[22], c[23] = new1, new2
    cfx = cfy = cfz = ctx = cty = ctz = 0.0
    for i in range(count):
        c = contacts[i]
        lam, l1, l2 = c[7], c[22], c[23]
        cfx += c[0] * lam + c[8] * l1 + c[11] * l2
        cfy += c[1] * lam + c[9] * l1 + c[12] * l2
        cfz += c[2] * lam + c[10] * l1 + c[13] * l2
        ctx += c[3] * lam + c[14] * l1 + c[17] * l2
        cty += c[4] * lam + c[15] * l1 + c[18] * l2
        ctz += c[16] * l1 + c[19] * l2
    inv_dt = 1.0 / dt
    return (
        nvx,
        nvy,
        nvz,
        nwx,
        nwy,
        nwz,
        cfx * inv_dt,
        cfy * inv_dt,
        cfz * inv_dt,
        ctx * inv_dt,
        cty * inv_dt,
        ctz * inv_dt,
    )


@njit(cache=True)
def _tangent_row(c, k, tx, ty, tz, rx, ry, rz, body):
    """Fill contact row ``c``'s tangent ``k`` (0 or 1): t, r × t and 1/K_t."""
    mt, ma, jt, ja = body[1], body[2], body[3], body[4]
    cx, cy, cz = ry * tz - rz * ty, rz * tx - rx * tz, rx * ty - ry * tx
    c[8 + 3 * k], c[9 + 3 * k], c[10 + 3 * k] = tx, ty, tz
    c[14 + 3 * k], c[15 + 3 * k], c[16 + 3 * k] = cx, cy, cz
    c[20 + k] = 1.0 / (
        (tx * tx + ty * ty) / mt + tz * tz / ma + (cx * cx + cy * cy) / jt + cz * cz / ja
    )


@njit(cache=True)
def _unit_cross(nx, ny, nz, ax, ay, az):
    """The unit vector n × a (a not parallel to n)."""
    x, y, z = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
    inv = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv
