"""Inverse kinematics over a grid of magnet poses, fast, for the jfa map (Figs. 3, 4).

A multi-start IK (:func:`sim.arm.ik.solve_magnet_ik`) at each of 10⁴ points would take minutes.
Here each point starts from an already solved neighbour, where damped Gauss–Newton converges
in about four steps; a point that does not converge within :data:`MAX_ITER` steps from its
neighbours is left for a repair pass. The order:

1. The start row, the grid row nearest pose 0 (the levitation pose), solved outward from
   pose 0's cell with pose 0's joints: the whole map continues from the arm configuration that
   holds the capsule, so σ is the one the arm would meet moving there from pose 0.
2. The columns right and left of pose 0 go to two processes (two cores). Each sweeps its rows
   away from the start row, up then down; a point is seeded first from the point next to it in
   the row already solved (same column), then from its row neighbour toward the plane's edge,
   then from the diagonal ones. Rows run from the plane's edge toward the centre so that the
   cells in the shadow of the excluded core around the capsule continue from the side.
3. Repair, per half: a flood fill from solved cells into unsolved ones, then a multi-start IK
   at a few cells along the border of each region still unsolved, flooding from any success.
   These regions are reachable only on another IK branch (or the neighbour seeds were
   blocked); what stays unsolved is outside the workspace or blocked by joint limits.

Continuation around a singular point (or around the capsule, where eq. 19's m̂_a winds) can
end on another branch, so the map can show a seam along the column through such a point or
between the halves below the capsule; the IK branch is the arm's, not an artefact of σ.
"""

from __future__ import annotations

import math
import multiprocessing
from collections import deque
from concurrent.futures import Executor, ProcessPoolExecutor

import numpy as np

from sim.arm.ik import descend
from sim.arm.model import ArmMagnet
from sim.arm.system import system_jacobians
from sim.params import Params

# IK tolerances at grid points: far below a grid step, and cheap near a neighbour's solution
# (Gauss–Newton converges quadratically there).
P_TOL_M = 1e-7
H_TOL_RAD = 1e-7
# From a neighbour's solution the descent converges in ~4 steps; 20 without success means
# out of reach (the repair's multi-start, with longer descents, catches the rare slow cases).
MAX_ITER = 20
_STALL_ITER = 4
# Multi-start in unsolved regions: this many border cells per region and round, this many
# random seeds each, with longer descents (random seeds start far from the answer).
_PICKS = 6
_MULTISTART = 10
_MAX_ITER_FAR = 150
_REPAIR_ROUNDS = 6
# A cell the flood fails to reach from this many solved neighbours is left to multi-start.
_FLOOD_ATTEMPTS = 3
_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
# Light damping: from a neighbour's solution the step is well conditioned.
_DAMPING = 1e-6

POOL_CONTEXT = "spawn"  # safe from a threaded caller (the console), unlike fork


def sigma_at(arm: ArmMagnet, params: Params, q_rad: np.ndarray, capsule_m: np.ndarray) -> float:
    """Largest singular value of J̃_FA⁺ (eq. 18) at joints ``q_rad``: 1/σ5 of J̃_FA.

    J̃_FA is 6×6 of rank ≤ 5 with the axial mount (the last joint only spins the dipole about
    itself: a zero column), so σ5 is its smallest nonzero singular value.
    """
    j = system_jacobians(arm, params, q_rad, capsule_m).j_fa_nondim
    s = np.linalg.svd(j, compute_uv=False)
    return float(1.0 / s[4]) if s[4] > 0 else math.inf


def wrap_joints(arm: ArmMagnet, q: np.ndarray) -> np.ndarray:
    """Joints with a range of ≥ 4π back into [−π, π): the same pose, far from the limits.

    Seeding each point from its neighbour lets the wrist wind up along a sweep; unwound, the
    clamp at ±2π never blocks a pose the arm reaches with a turn less.
    """
    q = q.copy()
    wide = (arm.q_upper_rad - arm.q_lower_rad) >= 4.0 * math.pi - 1e-9
    q[wide] = (q[wide] + math.pi) % (2.0 * math.pi) - math.pi
    return q


def ik_from_seed(
    arm: ArmMagnet,
    target_p: np.ndarray,
    target_m: np.ndarray,
    q0: np.ndarray,
    max_iter: int = MAX_ITER,
) -> tuple[np.ndarray, bool]:
    """The one descent (:func:`sim.arm.ik.descend`) from ``q0`` with the sweep's settings: tight
    tolerances, light damping (it starts at a neighbour's solution) and an early stop when it
    stalls. Returns the joints and whether they converged."""
    result = descend(
        arm,
        target_p,
        target_m,
        q0,
        position_tol_m=P_TOL_M,
        heading_tol_rad=H_TOL_RAD,
        max_iterations=max_iter,
        damping=_DAMPING,
        stall_iterations=_STALL_ITER,
    )
    return result.q_rad, result.converged


def random_seeds(arm: ArmMagnet, count: int, seed: int) -> list[np.ndarray]:
    """``count`` joint vectors uniform within the limits (clipped to ±π), reproducibly."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(arm.q_lower_rad, -math.pi)
    hi = np.minimum(arm.q_upper_rad, math.pi)
    return [rng.uniform(lo, hi) for _ in range(count)]


class _Grid:
    """The arrays of one block of the plane, and the per-point solve."""

    def __init__(self, arm, params, positions, dipoles, core, q=None, sigma=None):
        self.arm, self.params = arm, params
        self.capsule = np.asarray(params.scene.tank_center_m, dtype=float)
        self.positions, self.dipoles, self.core = positions, dipoles, core
        self.q = np.full((*core.shape, arm.n_joints), np.nan) if q is None else q
        self.sigma = np.full(core.shape, np.nan) if sigma is None else sigma

    def solved(self, i: int, j: int) -> bool:
        return not math.isnan(self.sigma[i, j])

    def solve(self, i: int, j: int, seeds, max_iter: int = MAX_ITER) -> bool:
        """Try ``seeds`` in turn at cell (i, j); store joints and σ of the first success."""
        for s in seeds:
            q, ok = ik_from_seed(self.arm, self.positions[i, j], self.dipoles[i, j], s, max_iter)
            if ok:
                q = wrap_joints(self.arm, q)
                self.q[i, j] = q
                self.sigma[i, j] = sigma_at(self.arm, self.params, q, self.capsule)
                return True
        return False


def _start_row(g: _Grid, i0: int, j0: int, q0: np.ndarray) -> None:
    """Row ``i0`` outward from cell ``j0`` (pose 0), each cell seeded by the one before."""
    n = g.core.shape[1]
    for cols in (range(j0, n), range(j0 - 1, -1, -1)):
        prev = None
        for j in cols:
            if g.core[i0, j]:
                prev = None
                continue
            first = [q0, *random_seeds(g.arm, 6, j)]
            near = [prev] if prev is not None else first
            if g.solve(i0, j, near) or (prev is not None and g.solve(i0, j, first)):
                prev = g.q[i0, j]
            else:
                prev = None


def _sweep_block(g: _Grid, i0: int) -> None:
    """Rows away from the solved row ``i0``; block column 0 is next to pose 0's column."""
    n_v, n_u = g.core.shape
    last_good = g.q[i0][~np.isnan(g.sigma[i0])]
    last = last_good[0] if len(last_good) else None
    for rows, step in ((range(i0 + 1, n_v), -1), (range(i0 - 1, -1, -1), 1)):
        for i in rows:
            ref = i + step  # the row solved before this one
            for j in range(n_u - 1, -1, -1):  # from the plane's edge toward the centre
                if g.core[i, j]:
                    continue
                seeds = []
                for a, b in ((ref, j), (i, j + 1), (ref, j + 1), (ref, j - 1)):
                    if 0 <= b < n_u and g.solved(a, b):
                        seeds.append(g.q[a, b])
                if not seeds and last is not None:
                    seeds = [last]
                if g.solve(i, j, seeds[:3]):
                    last = g.q[i, j]


def _repair(g: _Grid, q0: np.ndarray) -> int:
    """Fill cells the sweep missed but the arm reaches; return the number of multi-start hits.

    First a flood fill from solved neighbours; then, in every connected region still unsolved,
    a multi-start IK at a few cells spread along its border with the solved plane, and a flood
    fill from each success; repeated while a round finds something. A truly unreachable
    region costs a few multi-starts.
    """
    from scipy import ndimage

    n_v, n_u = g.core.shape
    attempts = np.zeros(g.core.shape, dtype=np.int16)
    tried = np.zeros(g.core.shape, dtype=bool)
    rng = np.random.default_rng(1)

    def flood(queue: deque) -> None:
        while queue:
            i, j = queue.popleft()
            for di, dj in _NEIGHBOURS:
                a, b = i + di, j + dj
                if not (0 <= a < n_v and 0 <= b < n_u) or g.core[a, b] or g.solved(a, b):
                    continue
                if attempts[a, b] >= _FLOOD_ATTEMPTS:
                    continue
                attempts[a, b] += 1
                if g.solve(a, b, [g.q[i, j]]):
                    queue.append((a, b))

    flood(deque(map(tuple, np.argwhere(~np.isnan(g.sigma)))))
    started = 0
    box = np.ones((3, 3))
    for _ in range(_REPAIR_ROUNDS):
        missing = np.isnan(g.sigma) & ~g.core & ~tried
        labels, count = ndimage.label(missing, structure=box)
        if count == 0:
            break
        # Cells touching the solved plane are the likeliest to be reachable on another branch.
        touching = ndimage.binary_dilation(~np.isnan(g.sigma), structure=box)
        progress = False
        for lab in range(1, count + 1):
            region = labels == lab
            cells = np.argwhere(region & touching)
            if len(cells) == 0:
                cells = np.argwhere(region)
            picks = cells[np.unique(np.linspace(0, len(cells) - 1, _PICKS).round().astype(int))]
            for i, j in picks[rng.permutation(len(picks))]:
                i, j = int(i), int(j)
                if g.solved(i, j):
                    continue  # filled by an earlier flood this round
                tried[i, j] = True
                seeds = [q0, g.arm.q_home_rad, *random_seeds(g.arm, _MULTISTART, i * n_u + j)]
                if g.solve(i, j, seeds, _MAX_ITER_FAR):
                    started += 1
                    progress = True
                    flood(deque([(i, j)]))
        if not progress:
            break
    return started


def _block(arm, params, positions, dipoles, core, q, sigma, i0, q0):
    """One half of the plane (start row already solved): sweep, then repair."""
    g = _Grid(arm, params, positions, dipoles, core, q, sigma)
    _sweep_block(g, i0)
    restarts = _repair(g, q0)
    return g.q, g.sigma, restarts


_WORKER_ARM: ArmMagnet | None = None


def _block_job(args: tuple):
    global _WORKER_ARM
    params = args[0]
    if _WORKER_ARM is None:  # one arm model per worker process, reused across calls
        _WORKER_ARM = ArmMagnet(params)
    return _block(_WORKER_ARM, *args)


def make_pool(workers: int = 2) -> ProcessPoolExecutor:
    """A process pool for repeated sweeps (spawned, so it is safe from threaded callers)."""
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context(POOL_CONTEXT)
    )


def sweep_plane(
    arm: ArmMagnet,
    params: Params,
    positions: np.ndarray,
    dipoles: np.ndarray,
    core: np.ndarray,
    start: tuple[int, int],
    q0: np.ndarray,
    *,
    workers: int = 1,
    pool: Executor | None = None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """IK and σ at every cell of a plane grid.

    Args:
        positions, dipoles: Magnet positions [m] and wanted dipoles, (n_v, n_u, 3).
        core: (n_v, n_u) cells to skip.
        start: Cell (row, column) nearest pose 0, where the sweep begins with joints ``q0``.
        workers: 1 computes here; 2 sends the halves to two processes (``pool`` if given).

    Returns:
        Joints (n_v, n_u, n joints) and σ (n_v, n_u), NaN where unreachable, and the number of
        multi-start IK solutions the repair began a flood from (0 when every solved cell
        continues from pose 0 through its neighbours).
    """
    g = _Grid(arm, params, positions, dipoles, core)
    i0, j0 = start
    _start_row(g, i0, j0, q0)
    n_u = core.shape[1]
    halves = [np.arange(j0, n_u), np.arange(j0 - 1, -1, -1)]  # block column 0 next to pose 0
    jobs = [
        (params, positions[:, c], dipoles[:, c], core[:, c], g.q[:, c], g.sigma[:, c], i0, q0)
        for c in halves
        if len(c)
    ]
    if pool is None and workers == 1:
        results = [_block(arm, *job) for job in jobs]
    elif pool is not None:
        results = list(pool.map(_block_job, jobs))
    else:
        with make_pool(min(workers, 2)) as ex:
            results = list(ex.map(_block_job, jobs))
    restarts = 0
    for cols, (q, sigma, extra) in zip([c for c in halves if len(c)], results, strict=True):
        g.q[:, cols], g.sigma[:, cols] = q, sigma
        restarts += extra
    return g.q, g.sigma, restarts
