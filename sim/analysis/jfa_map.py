"""The largest singular value of J̃_FA⁺ over planes through the capsule (the paper's Figs. 3, 4).

For every magnet position p_a on a square of the y–z or x–z plane through the capsule (the tank
centre), the actuator heading m̂_a comes from eq. (19) so that the field at the capsule points
along the wanted heading ĥ; inverse kinematics gives the arm's joints q; the value mapped is
the largest singular value of J̃_FA⁺ (eq. 18), i.e. 1/σ5 of J̃_FA. J̃_FA is 6×6 of rank ≤ 5 for
the axial mount (the last joint spins the dipole about itself, a zero column), so σ5 is its
smallest nonzero singular value. The paper calls the region above ≈ 70 near-singular.

Speed: IK at 10⁴ points per plane, each started from a solved neighbour and the two halves
of the plane on two processes (see :mod:`sim.analysis.ik_sweep`): a few seconds per plane.

:func:`compute_slice` is the entry point for other code (the console calls it in a
background thread); :func:`jfa_report` adds the force poses of :mod:`sim.analysis.force_poses`
and the metrics; :mod:`sim.analysis.jfa_plot` draws the PNG.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from sim.analysis.ik_sweep import make_pool, sweep_plane, wrap_joints
from sim.arm.model import ArmMagnet
from sim.errors import InvalidInputError, OutOfRangeError
from sim.magnetics.dipole import actuator_heading, nondimensional_jacobian
from sim.params import Params
from sim.validation import unit_vector3

#: The paper's threshold on the largest singular value of J̃_FA⁺ for "near a singularity".
NEAR_SINGULAR = 70.0

#: Grid point status codes in :attr:`JfaSlice.status`.
REACHABLE, CORE, UNREACHABLE = 0, 1, 2

PLANES = ("yz", "xz")


def parse_heading(text: str) -> np.ndarray:
    """A heading from ``-z``, ``+x``, ``y`` or ``x,y,z`` (normalized); raise on bad text."""
    s = text.strip().lower().replace(" ", "")
    axes = {"x": 0, "y": 1, "z": 2}
    if s.lstrip("+-") in axes and len(s) <= 2:
        v = np.zeros(3)
        v[axes[s[-1]]] = -1.0 if s.startswith("-") else 1.0
        return v
    try:
        v = np.array([float(x) for x in s.split(",")])
    except ValueError as exc:
        raise InvalidInputError("heading", text, "-z, +x, y or three numbers x,y,z") from exc
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise InvalidInputError("heading", text, "a nonzero finite vector x,y,z")
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class JfaSlice:
    """One plane of the map.

    Attributes:
        plane: ``"yz"`` or ``"xz"``.
        heading: Wanted capsule (field) heading ĥ.
        capsule_m: The capsule position the plane passes through [m].
        u_m, v_m: World coordinates along the plane's horizontal axis (y or x) and z [m], 1-D.
        magnet_positions_m: World position of every grid point, shape (len(v), len(u), 3) [m].
        dipoles: m̂_a from eq. (19) at every grid point, same shape.
        sigma: Largest singular value of J̃_FA⁺, shape (len(v), len(u)); NaN where unreachable
            or inside the excluded core around the capsule.
        sigma_f: Largest singular value of J̃_F⁺ (1/σ5 of J̃_F, eq. 16) at the same poses: the
            magnetics alone, without the arm (NaN in the core only).
        q_rad: Joints from IK, shape (len(v), len(u), 6); NaN where unreachable.
        status: :data:`REACHABLE`, :data:`CORE` or :data:`UNREACHABLE` per point.
        ik_restarts: Multi-start IK solutions the sweep's repair flooded from: 0 when the whole
            reachable plane continues from pose 0's joints through neighbours; more when parts
            are reached only on another IK branch (σ can jump across their borders).
        compute_seconds: Wall time of the computation [s].
    """

    plane: str
    heading: np.ndarray
    capsule_m: np.ndarray
    u_m: np.ndarray
    v_m: np.ndarray
    magnet_positions_m: np.ndarray
    dipoles: np.ndarray
    sigma: np.ndarray
    sigma_f: np.ndarray
    q_rad: np.ndarray
    status: np.ndarray
    ik_restarts: int = 0
    compute_seconds: float = field(default=0.0)

    def __iter__(self):
        """``positions, sigma = compute_slice(...)``: grid world positions and the σ array."""
        return iter((self.magnet_positions_m, self.sigma))

    @property
    def reachable_fraction(self) -> float:
        """Share of the grid (outside the core) the arm reaches."""
        outside = self.status != CORE
        return float(np.mean(self.status[outside] == REACHABLE))

    @property
    def near_singular_fraction(self) -> float:
        """Share of the reachable plane where the value exceeds :data:`NEAR_SINGULAR`."""
        ok = self.status == REACHABLE
        return float(np.mean(self.sigma[ok] > NEAR_SINGULAR)) if ok.any() else math.nan


def plane_grid(
    capsule_m: np.ndarray, plane: str, points: int, half_width_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid of magnet positions on ``plane`` through the capsule: (u, v, positions (n, n, 3))."""
    if plane not in PLANES:
        raise InvalidInputError("plane", plane, f"one of {PLANES}")
    axis = 1 if plane == "yz" else 0
    u = capsule_m[axis] + np.linspace(-half_width_m, half_width_m, points)
    v = capsule_m[2] + np.linspace(-half_width_m, half_width_m, points)
    pos = np.empty((points, points, 3))
    pos[...] = capsule_m
    pos[..., axis] = u[None, :]
    pos[..., 2] = v[:, None]
    return u, v, pos


def reference_q(
    arm: ArmMagnet, params: Params, heading: np.ndarray, q_seed_rad: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Joints of the levitation pose for ``heading`` (pose 0), the sweep's start, and its p [m]."""
    from sim.analysis.force_poses import levitation_p
    from sim.arm.ik import solve_magnet_ik

    capsule = np.asarray(params.scene.tank_center_m, dtype=float)
    p = levitation_p(params, heading)
    ik = solve_magnet_ik(arm, capsule - p, actuator_heading(p, heading), q_seed_rad)
    return wrap_joints(arm, ik.q_rad), p


def compute_slice(
    arm: ArmMagnet,
    params: Params,
    heading: np.ndarray,
    plane: str = "yz",
    points: int = 101,
    *,
    half_width_m: float = 0.45,
    core_radius_m: float = 0.1,
    workers: int = 1,
    q_seed_rad: np.ndarray | None = None,
    pool: ProcessPoolExecutor | None = None,
) -> JfaSlice:
    """Map the largest singular value of J̃_FA⁺ on one plane through the capsule.

    Args:
        arm, params: The arm model and parameters (the capsule sits at the tank centre).
        heading: Wanted capsule heading ĥ (unit vector); m̂_a follows from eq. (19).
        plane: ``"yz"`` (Figs. 3a, 4a) or ``"xz"`` (Figs. 3b, 4b).
        points: Grid points per axis (≥ 5).
        half_width_m: Half the side of the square, centred on the capsule [m].
        core_radius_m: Points with ‖p‖ below this are skipped [m].
        workers: 1 computes in the calling thread (no processes); 2 sends the halves of the
            plane left and right of pose 0 to two spawned processes (both cores).
        q_seed_rad: Seed of the levitation pose's IK (default: the arm's home).
        pool: An executor from :func:`sim.analysis.ik_sweep.make_pool` to reuse across calls
            (its workers keep their arm model); overrides ``workers``.

    Returns:
        A :class:`JfaSlice`; unpacks as ``positions, sigma``.
    """
    start = time.perf_counter()
    heading = unit_vector3("heading", heading)
    if not (isinstance(points, int | np.integer) and 5 <= points <= 2001):
        raise OutOfRangeError("points", points, "an integer in [5, 2001]")
    if not 0.0 < core_radius_m < half_width_m:
        raise OutOfRangeError("core_radius_m", core_radius_m, f"in (0, {half_width_m})")
    if workers < 1:
        raise OutOfRangeError("workers", workers, "at least 1")
    capsule = np.asarray(params.scene.tank_center_m, dtype=float)
    u, v, pos = plane_grid(capsule, plane, points, half_width_m)
    p = capsule - pos  # p = p_c − p_a (eq. 1)
    r = np.linalg.norm(p, axis=-1)
    core = r < core_radius_m
    dip = np.zeros_like(pos)
    dip[~core] = actuator_heading(p[~core], heading)
    sigma_f = np.full(core.shape, np.nan)
    jf = nondimensional_jacobian(
        p[~core], dip[~core], params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    )
    sigma_f[~core] = 1.0 / np.linalg.svd(jf, compute_uv=False)[:, 4]

    q0, p0 = reference_q(arm, params, heading, q_seed_rad)
    start_cell = _nearest_cell(u, v, capsule - p0, plane, core)
    q, sigma, restarts = sweep_plane(
        arm, params, pos, dip, core, start_cell, q0, workers=workers, pool=pool
    )
    status = np.full(core.shape, UNREACHABLE, dtype=np.int8)
    status[~np.isnan(sigma)] = REACHABLE
    status[core] = CORE
    return JfaSlice(
        plane,
        heading,
        capsule,
        u,
        v,
        pos,
        dip,
        sigma,
        sigma_f,
        q,
        status,
        restarts,
        time.perf_counter() - start,
    )


def _nearest_cell(u, v, position_m, plane, core) -> tuple[int, int]:
    """Grid cell nearest a magnet position (pose 0), moved off the core if need be."""
    axis = 1 if plane == "yz" else 0
    i = int(np.clip(np.abs(v - position_m[2]).argmin(), 0, len(v) - 1))
    j = int(np.clip(np.abs(u - position_m[axis]).argmin(), 0, len(u) - 1))
    while core[i, j] and i < len(v) - 1:  # pose 0 lies outside any sensible core: a guard
        i += 1
    return i, j


@dataclass(frozen=True)
class JfaReport:
    """The jfa-map report: the slices, the fifteen force poses, and the metrics."""

    slices: dict[str, JfaSlice]
    poses: list
    metrics: dict


def _lookup(sl: JfaSlice, position_m: np.ndarray) -> float:
    """σ at the grid point nearest ``position_m`` (NaN off the grid or where unreachable)."""
    axis = 1 if sl.plane == "yz" else 0
    du = sl.u_m[1] - sl.u_m[0]
    j = int(round((position_m[axis] - sl.u_m[0]) / du))
    i = int(round((position_m[2] - sl.v_m[0]) / du))
    if not (0 <= i < len(sl.v_m) and 0 <= j < len(sl.u_m)):
        return math.nan
    return float(sl.sigma[i, j])


def path_sigma_max(sl: JfaSlice, start_m: np.ndarray, end_m: np.ndarray, samples: int = 60):
    """Largest mapped σ on the straight segment between two magnet positions on the plane.

    NaN if the segment crosses an unreachable or unmapped cell. This is how the paper argues
    that going from pose 0 to pose 13 passes the wrist singularity (sec. 2.1), read off the
    map's nearest grid points.
    """
    values = [_lookup(sl, start_m + t * (end_m - start_m)) for t in np.linspace(0, 1, samples)]
    return math.nan if any(math.isnan(v) for v in values) else float(max(values))


def eq19_check(arm: ArmMagnet, sl: JfaSlice) -> tuple[float, float]:
    """At every reachable point: the largest position error [m] of the IK and the largest angle
    [rad] between the arm's dipole and eq. (19)'s m̂_a (both ~1e-7 by the IK tolerances)."""
    p_err = h_err = 0.0
    for i, j in np.argwhere(sl.status == REACHABLE):
        pose = arm.magnet_pose(sl.q_rad[i, j])
        p_err = max(p_err, float(np.linalg.norm(pose.position_m - sl.magnet_positions_m[i, j])))
        cos = float(np.clip(pose.dipole @ sl.dipoles[i, j], -1.0, 1.0))
        h_err = max(h_err, math.acos(cos))
    return p_err, h_err


def jfa_report(
    arm: ArmMagnet,
    params: Params,
    heading: np.ndarray,
    planes: tuple[str, ...] = PLANES,
    points: int = 101,
    *,
    workers: int = 2,
    half_width_m: float = 0.45,
    core_radius_m: float = 0.1,
) -> JfaReport:
    """Compute the map on ``planes`` and the force poses; assemble ``metrics.json``'s content.

    The fifteen force poses are solved whatever ``planes`` holds: ``unreachable_forces``
    always covers all of them.
    """
    from sim.analysis.force_poses import FORCE_SET, solve_force_poses

    heading = unit_vector3("heading", heading)
    slices: dict[str, JfaSlice] = {}
    pool = make_pool(min(workers, 2)) if workers > 1 else None  # one spawn for all planes
    try:
        for plane in planes:
            slices[plane] = compute_slice(
                arm,
                params,
                heading,
                plane,
                points,
                half_width_m=half_width_m,
                core_radius_m=core_radius_m,
                workers=workers,
                pool=pool,
            )
    finally:
        if pool is not None:
            pool.shutdown()
    q0, _ = reference_q(arm, params, heading)
    poses = solve_force_poses(arm, params, heading, q_seed_rad=q0)
    pose0 = poses[0]
    specs = {s.number: s for s in FORCE_SET}
    pose_rows = []
    for pose in poses:
        row = pose.as_dict()
        row["planes"] = list(specs[pose.number].planes)
        row["off_plane_m"] = {pl: pose.off_plane_m(pl) for pl in specs[pose.number].planes}
        row["path_sigma_max_from_pose0"] = {
            pl: _nan_to_none(
                path_sigma_max(slices[pl], pose0.magnet_position_m, pose.magnet_position_m)
            )
            for pl in specs[pose.number].planes
            if pl in slices and pose.reachable and pose0.reachable
        }
        pose_rows.append(row)
    reach = np.concatenate([s.status[s.status != CORE] == REACHABLE for s in slices.values()])
    hot = np.concatenate([s.sigma[s.status == REACHABLE] > NEAR_SINGULAR for s in slices.values()])
    by_plane = {}
    for name, sl in slices.items():
        ok = sl.sigma[sl.status == REACHABLE]
        p_err, h_err = eq19_check(arm, sl)
        by_plane[name] = {
            "near_singular_fraction": sl.near_singular_fraction,
            "reachable_fraction": sl.reachable_fraction,
            "sigma_min": float(ok.min()) if ok.size else None,
            "sigma_median": float(np.median(ok)) if ok.size else None,
            "sigma_max": float(ok.max()) if ok.size else None,
            "sigma_f_max": float(np.nanmax(sl.sigma_f)),
            "ik_restarts": sl.ik_restarts,
            "ik_max_position_error_m": p_err,
            "eq19_max_dipole_error_rad": h_err,
            "compute_seconds": sl.compute_seconds,
        }
    metrics = {
        "heading": heading.tolist(),
        "planes": list(planes),
        "grid": [points, points],
        "grid_points_per_axis": points,
        "half_width_m": half_width_m,
        "core_radius_m": core_radius_m,
        "workers": workers,
        "levitation_distance_m": float(np.linalg.norm(pose0.p_m)),
        "levitation_magnet_position_m": pose0.magnet_position_m.tolist(),
        "near_singular_threshold": NEAR_SINGULAR,
        "near_singular_fraction": float(hot.mean()) if hot.size else None,
        "reachable_fraction": float(reach.mean()) if reach.size else None,
        "unreachable_forces": [p.number for p in poses if not p.reachable],
        "near_singular_forces": [p.number for p in poses if p.sigma > NEAR_SINGULAR],
        "force_magnitude_n": float(np.linalg.norm(poses[1].force_n)),
        "by_plane": by_plane,
        "map_seconds": float(sum(s.compute_seconds for s in slices.values())),
        "force_poses": pose_rows,
    }
    return JfaReport(slices, poses, metrics)


def _nan_to_none(x: float) -> float | None:
    return None if math.isnan(x) else x
