"""The exam's tour: an order of the chosen views, clear paths between them, and a timeline.

Paths run on a graph of free positions (grid nodes where the capsule's centre sphere keeps the
margin from the wall; edges between neighbours whose straight segment keeps it too), shortest
by Dijkstra, then shortened by skipping nodes while the straight cut stays clear. The order is
a nearest-neighbour tour from the start, improved by 2-opt, on the time each leg takes.

Timing (:class:`TourTiming`): the capsule moves at ``speed_m_s`` along a path (speeds the
closed loop tracks with its velocity feed-forward) and turns its heading at ``turn_rad_s`` at
most, the heading slerped over the leg; a leg lasts the longer of the two; at each view it
dwells ``dwell_s``. :class:`ExamTour` is the resulting reference: position and heading against
time, the interface of :class:`sim.scenario.maneuvers.Maneuver` (``reference``,
``duration_s``, ``name``, ``weights``), so the preset runner and the loop play it as they play
the paper's maneuvers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from sim.errors import OutOfRangeError
from sim.scenario.exam.lumen import Lumen
from sim.scenario.maneuvers import ManeuverName, Reference, _slerp

#: Spacing of the clearance samples along a straight cut [m].
CUT_STEP_M = 0.002


@dataclass(frozen=True)
class TourTiming:
    """Speeds of the tour (SI units).

    Attributes:
        speed_m_s: Path speed [m/s], (0, 0.05].
        turn_rad_s: Largest heading rate [rad/s], (0, π]. 12°/s: the controller turns the
            heading in the force rows' null space, damped; at 25°/s it lagged, gave heading up,
            and its transient passed configurations whose realized w fell to a fifth of the
            gate's prediction for the reference (the default stomach, 0.5 mm noise; at 12°/s
            the realized w stayed above twice the threshold).
        dwell_s: Time held at each view [s], ≥ 0.
    """

    speed_m_s: float = 0.008
    turn_rad_s: float = math.radians(12.0)
    dwell_s: float = 0.6

    def __post_init__(self) -> None:
        if not 0.0 < self.speed_m_s <= 0.05:
            raise OutOfRangeError("speed_m_s", self.speed_m_s, "(0, 0.05] m/s")
        if not 0.0 < self.turn_rad_s <= math.pi:
            raise OutOfRangeError("turn_rad_s", self.turn_rad_s, "(0, π] rad/s")
        if not 0.0 <= self.dwell_s <= 60.0:
            raise OutOfRangeError("dwell_s", self.dwell_s, "[0, 60] s")

    def leg_s(self, length_m: float, angle_rad: float) -> float:
        """Duration of a leg [s] (module docstring)."""
        return max(length_m / self.speed_m_s, angle_rad / self.turn_rad_s, 1e-3)


def angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between unit vectors [rad]."""
    return math.acos(min(1.0, max(-1.0, float(np.dot(a, b)))))


class FreeSpaceGraph:
    """Clear paths for the capsule's centre between points of the lumen (module docstring)."""

    def __init__(self, lumen: Lumen, nodes_m: np.ndarray, spacing_m: float, margin_m: float):
        self.lumen = lumen
        self.margin_m = margin_m
        self.nodes_m = np.asarray(nodes_m, dtype=float)
        self._tree = cKDTree(self.nodes_m)
        pairs = self._tree.query_pairs(1.75 * spacing_m, output_type="ndarray")
        clear = np.array([self.clear(self.nodes_m[i], self.nodes_m[j]) for i, j in pairs], bool)
        pairs = pairs[clear] if len(pairs) else pairs
        length = np.linalg.norm(self.nodes_m[pairs[:, 0]] - self.nodes_m[pairs[:, 1]], axis=1)
        n = len(self.nodes_m)
        self._graph = sparse.coo_matrix((length, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()

    def clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the centre sphere keeps the margin along the straight cut a → b."""
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / CUT_STEP_M)) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        gap = -self.lumen.signed_distance_m(pts) - self.lumen.capsule.radius_m
        return bool((gap >= self.margin_m).all())

    def nearest_node(self, point_m: np.ndarray) -> int:
        """The node nearest to ``point_m`` with a clear cut to it (else the nearest)."""
        _, idx = self._tree.query(point_m, k=min(8, len(self.nodes_m)))
        for i in np.atleast_1d(idx):
            if self.clear(np.asarray(point_m, float), self.nodes_m[i]):
                return int(i)
        return int(np.atleast_1d(idx)[0])

    def distances(self, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Graph distances [m] and predecessors from each source node to every node."""
        d, pred = dijkstra(self._graph, directed=False, indices=sources, return_predecessors=True)
        return d, pred

    def path(self, a_m: np.ndarray, b_m: np.ndarray, pred_row: np.ndarray, ia: int, ib: int):
        """Polyline [m] from a to b through the nodes (shortened), given Dijkstra's
        predecessors from node ``ia``; None when b's node is unreachable."""
        if self.clear(a_m, b_m):
            return np.array([a_m, b_m])
        chain = [ib]
        while chain[-1] != ia:
            k = pred_row[chain[-1]]
            if k < 0:
                return None
            chain.append(int(k))
        pts = [np.asarray(a_m, float), *self.nodes_m[chain[::-1]], np.asarray(b_m, float)]
        out = [pts[0]]
        i = 0
        while i < len(pts) - 1:  # shortcut: the farthest point with a clear cut
            j = len(pts) - 1
            while j > i + 1 and not self.clear(pts[i], pts[j]):
                j -= 1
            out.append(pts[j])
            i = j
        return np.array(out)


def order_views(cost: np.ndarray) -> list[int]:
    """An open tour over views 1..n−1 starting at 0 (index 0 = the start): nearest neighbour,
    then 2-opt on ``cost`` (an (n, n) matrix, asymmetric allowed, inf = impossible)."""
    n = len(cost)
    tour, left = [0], set(range(1, n))
    while left:
        last = tour[-1]
        nxt = min(left, key=lambda j: cost[last, j])
        tour.append(nxt)
        left.remove(nxt)

    def length(t: list[int]) -> float:
        return float(sum(cost[t[k], t[k + 1]] for k in range(len(t) - 1)))

    best = length(tour)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                cand = tour[:i] + tour[i : j + 1][::-1] + tour[j + 1 :]
                c = length(cand)
                if c < best - 1e-9:
                    tour, best, improved = cand, c, True
    return tour


@dataclass(frozen=True)
class ExamTour:
    """The exam's reference: knots of time, position and heading (module docstring).

    Attributes:
        times_s: (k,) increasing knot times from the tour's start [s].
        positions_m: (k, 3) positions [m]; linear between knots.
        headings: (k, 3) unit headings; slerped between knots.
        view_times_s: (v,) times at which each view is reached [s].
        view_ids: (v,) the views' ids, in tour order.
        name: The preset's name.
        weights: W the tour asks of the controller (None: the controller's).
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    headings: np.ndarray
    view_times_s: np.ndarray
    view_ids: tuple[int, ...]
    name: ManeuverName = ManeuverName.AUTO_EXAM
    weights: tuple[float, ...] | None = None

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1]) if len(self.times_s) else 0.0

    def reference(self, t_s: float) -> Reference:
        """Wanted position and heading ``t_s`` after the tour's start (held past its end)."""
        t = min(max(float(t_s), 0.0), self.duration_s)
        k = int(np.searchsorted(self.times_s, t, side="right") - 1)
        k = min(max(k, 0), len(self.times_s) - 1)
        if k == len(self.times_s) - 1:
            return Reference(self.positions_m[k].copy(), self.headings[k].copy())
        span = self.times_s[k + 1] - self.times_s[k]
        s = 0.0 if span <= 0 else (t - self.times_s[k]) / span
        pos = self.positions_m[k] + s * (self.positions_m[k + 1] - self.positions_m[k])
        return Reference(pos, _slerp(self.headings[k], self.headings[k + 1], s))

    def until(self, t_s: float) -> ExamTour:
        """The tour cut at ``t_s`` (held there): knots before it, the reference at it; the
        views reached before it."""
        t = min(max(float(t_s), 0.0), self.duration_s)
        keep = self.times_s < t
        ref = self.reference(t)
        seen = self.view_times_s <= t
        return ExamTour(
            np.append(self.times_s[keep], t),
            np.vstack([self.positions_m[keep], ref.position_m]),
            np.vstack([self.headings[keep], ref.heading]),
            self.view_times_s[seen],
            tuple(v for v, s in zip(self.view_ids, seen, strict=True) if s),
            self.name,
            self.weights,
        )

    def sample_times(self, max_step_s: float) -> np.ndarray:
        """Times covering the whole tour at most ``max_step_s`` apart, knots included."""
        out = []
        for a, b in zip(self.times_s[:-1], self.times_s[1:], strict=True):
            n = max(1, int(math.ceil((b - a) / max_step_s)))
            out.append(a + (b - a) * np.arange(n) / n)
        out.append(self.times_s[-1:])
        return np.concatenate(out)
