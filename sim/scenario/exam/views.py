"""Candidate capsule poses in the lumen and the faces each one sees.

Positions: the nodes of a cubic grid (``spacing_m``) inside the lumen where the capsule, in
some heading, keeps ``margin_m`` from the wall. Headings: ``n_headings`` directions spread
evenly over the sphere (a Fibonacci lattice). A pose (position, heading) is a candidate when the
capsule in that heading is clear of the wall (:meth:`Lumen.capsule_clearance_m`).

Visibility is :func:`sim.camera.visible_faces`' rule (first hit, working distance, incidence,
field of view), evaluated for many poses at once: the faces within the working distance of
each position are found once (a k-d tree) and each heading only tests those. The result is the
same set of faces as :func:`sim.camera.visible_faces` (``tests/scenario/exam/test_views.py``
checks it pose by pose), without scanning the whole mesh per pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from sim.camera import ViewingLimits, camera_pose
from sim.camera.optics import CameraPose
from sim.frames import capsule_frame
from sim.scenario.exam.lumen import Lumen


def sphere_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (Fibonacci lattice), first ≈ down."""
    k = np.arange(n) + 0.5
    z = -1.0 + 2.0 * k / n  # from the bottom up
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def lens_pose(lumen: Lumen, position_m: np.ndarray, heading: np.ndarray) -> CameraPose:
    """The lens pose of a capsule at ``position_m`` pointing along ``heading`` (roll: the
    capsule frame's; the circular field of view makes coverage independent of roll)."""
    rot = capsule_frame(np.asarray(heading, dtype=float))
    return CameraPose(np.asarray(position_m, float) + lumen.capsule.lens_offset_m * rot[:, 2], rot)


def free_positions(lumen: Lumen, spacing_m: float, margin_m: float) -> np.ndarray:
    """Grid nodes [m] where the capsule's centre sphere keeps ``margin_m`` from the wall."""
    lo, hi = lumen.bounds_m()
    axes = [np.arange(lo[k] + 0.5 * spacing_m, hi[k], spacing_m) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    sd = lumen.signed_distance_m(grid)
    return grid[-sd - lumen.capsule.radius_m >= margin_m]


@dataclass(frozen=True)
class ViewSet:
    """Candidate poses and what each sees.

    Attributes:
        positions_m: (n, 3) capsule centres [m].
        headings: (n, 3) unit headings.
        clearance_m: (n,) gap between the capsule and the wall [m].
        seen: (n, n_faces) sparse boolean matrix, row i = faces seen from pose i.
    """

    positions_m: np.ndarray
    headings: np.ndarray
    clearance_m: np.ndarray
    seen: sparse.csr_matrix

    def __len__(self) -> int:
        return len(self.positions_m)

    def subset(self, rows: np.ndarray) -> ViewSet:
        """The views ``rows`` (indices or a boolean mask), in order."""
        rows = np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows)
        return ViewSet(
            self.positions_m[rows], self.headings[rows], self.clearance_m[rows], self.seen[rows]
        )

    def faces(self, i: int) -> np.ndarray:
        """Faces seen from pose ``i`` (sorted indices; a view into the matrix)."""
        m = self.seen
        return m.indices[m.indptr[i] : m.indptr[i + 1]]


#: Edge of the cells whose faces within reach are cached together [m].
NEAR_CELL_M = 0.008


class ViewComputer:
    """Faces seen from capsule poses, by :func:`sim.camera.visible_faces`' rule (module doc)."""

    def __init__(self, lumen: Lumen, limits: ViewingLimits | None = None) -> None:
        self.lumen = lumen
        self.limits = limits = limits or ViewingLimits()
        scene = lumen.scene
        self._tree = cKDTree(scene.face_centroids_m)
        self._cos_fov = math.cos(math.radians(0.5 * limits.fov_deg))
        self._cos_inc = math.cos(math.radians(limits.max_incidence_deg)) - 1e-12
        self._reach = limits.working_distance_m + lumen.capsule.lens_offset_m
        self._near: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def near_faces(self, position_m: np.ndarray):
        """(faces, their centroids, their normals) within reach of any lens pose of a capsule
        centred at ``position_m``: a superset, cached per cell of :data:`NEAR_CELL_M`."""
        cell = tuple(int(k) for k in np.floor(np.asarray(position_m) / NEAR_CELL_M))
        hit = self._near.get(cell)
        if hit is None:
            centre = (np.asarray(cell) + 0.5) * NEAR_CELL_M
            reach = self._reach + 0.5 * math.sqrt(3.0) * NEAR_CELL_M + 1e-9
            idx = np.sort(np.asarray(self._tree.query_ball_point(centre, reach), dtype=np.int64))
            scene = self.lumen.scene
            hit = (idx, scene.face_centroids_m[idx], scene.face_normals[idx])
            if len(self._near) > 4096:
                self._near.clear()
            self._near[cell] = hit
        return hit

    def seen_from(self, pose: CameraPose, near=None) -> np.ndarray:
        """Sorted faces seen from the lens ``pose``; ``near``: a superset of the faces it can
        see as :meth:`near_faces` gives it (None: every face)."""
        scene = self.lumen.scene
        if near is None:
            near = (np.arange(scene.n_faces), scene.face_centroids_m, scene.face_normals)
        idx, cen, nor = near
        if len(idx) == 0:
            return idx
        v = cen - pose.origin_m
        dist = np.sqrt(np.einsum("ij,ij->i", v, v))
        ok = np.flatnonzero((dist <= self.limits.working_distance_m) & (dist > 1e-9))
        u = v[ok] / dist[ok, None]
        keep = (u @ pose.axis >= self._cos_fov) & (
            np.abs(np.einsum("ij,ij->i", u, nor[ok])) >= self._cos_inc
        )
        sel, u = ok[keep], u[keep]
        if len(sel) == 0:
            return idx[sel]
        faces = idx[sel]
        hits = scene.cast(pose.origin_m, u)
        return faces[hits.face == faces]  # idx sorted, so these are too

    def seen_by_capsule(self, position_m: np.ndarray, orientation_wxyz: np.ndarray) -> np.ndarray:
        """Faces seen by a capsule at its (true) pose, as the console's coverage counts them."""
        pose = camera_pose(position_m, orientation_wxyz, self.lumen.capsule.lens_offset_m)
        return self.seen_from(pose, self.near_faces(position_m))

    def view_set(self, positions_m: np.ndarray, headings: np.ndarray, margin_m: float) -> ViewSet:
        """Every clear (position, heading) pair of the given positions and headings."""
        rows, cols = [], []
        keep_p, keep_h, keep_c = [], [], []
        headings = np.asarray(headings, dtype=float)
        for p in np.asarray(positions_m, dtype=float):
            gap = self.lumen.capsule_clearance_m(np.repeat(p[None], len(headings), 0), headings)
            ok = np.flatnonzero(gap >= margin_m)
            if len(ok) == 0:
                continue
            near = self.near_faces(p)
            for j in ok:
                faces = self.seen_from(lens_pose(self.lumen, p, headings[j]), near)
                rows.append(np.full(len(faces), len(keep_p)))
                cols.append(faces)
                keep_p.append(p)
                keep_h.append(headings[j])
                keep_c.append(gap[j])
        n = len(keep_p)
        r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        c = np.concatenate(cols) if cols else np.zeros(0, np.int64)
        seen = sparse.csr_matrix(
            (np.ones(len(r), dtype=bool), (r, c)), shape=(n, self.lumen.scene.n_faces)
        )
        return ViewSet(
            np.asarray(keep_p).reshape(-1, 3),
            np.asarray(keep_h).reshape(-1, 3),
            np.asarray(keep_c),
            seen,
        )

    def save(self, views: ViewSet, path) -> None:
        """Write a view set (``.npz``)."""
        m = views.seen
        np.savez(
            path, positions_m=views.positions_m, headings=views.headings,
            clearance_m=views.clearance_m, indptr=m.indptr, indices=m.indices,
            n_faces=np.array([m.shape[1]]),
        )  # fmt: skip

    @staticmethod
    def load(path) -> ViewSet:
        """Read what :meth:`save` wrote."""
        with np.load(path) as z:
            n = len(z["positions_m"])
            seen = sparse.csr_matrix(
                (np.ones(len(z["indices"]), bool), z["indices"], z["indptr"]),
                shape=(n, int(z["n_faces"][0])),
            )
            return ViewSet(z["positions_m"], z["headings"], z["clearance_m"], seen)
