"""Weighted greedy set cover of the mucosa by capsule views, every landmark made complete.

Each face f carries a weight ``a_f / A + a_f / A_L(f)`` (its share of the whole mucosa plus its
share of its landmark): a small landmark (the cardia, the pylorus) then counts as much as a large
one, so the cover does not leave one incomplete for a few more percent of the fundus. The greedy
step takes the view with the largest weight of faces not yet covered (lazily: gains only shrink
as faces get covered, so a view whose stale gain still tops the heap after re-evaluation is the
best), optionally scaled by a preference per view (higher w is preferred). A view is accepted
only if ``admit`` (the gate, in the planner) says so; ``admit`` may also hand back a replacement
view (the pose the gate predicts the arm reaches, e.g. with the heading it can actually give),
whose faces are then re-scored. The cover stops when the covered fraction of the total area and
of every landmark reach their targets, when nothing more can be gained, or at ``max_views``.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.errors import OutOfRangeError


@dataclass(frozen=True)
class CoverTargets:
    """When the cover is good enough.

    Attributes:
        total: Fraction of the mucosa's area to cover, (0, 1].
        landmark: Fraction of each landmark's area to cover, (0, 1].
        max_views: Largest number of views selected.
        min_gain: Stop when the best view adds less than this weight (of the ≈ 2 the whole
            mucosa weighs).
    """

    total: float = 0.985
    landmark: float = 0.97
    max_views: int = 120
    min_gain: float = 2e-4

    def __post_init__(self) -> None:
        for name in ("total", "landmark"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise OutOfRangeError(name, v, "a fraction in (0, 1]")
        if self.max_views < 1:
            raise OutOfRangeError("max_views", self.max_views, ">= 1")


@dataclass(frozen=True)
class CoverResult:
    """The selected views, in the order chosen, and what they cover.

    Attributes:
        chosen: Indices of the chosen views (into the caller's list, or replacements' ids).
        covered: (n_faces,) bool, faces covered by the chosen views (and ``already``).
        refused: Indices of views ``admit`` refused.
    """

    chosen: list[int]
    covered: np.ndarray
    refused: list[int]


def face_weights(areas_m2: np.ndarray, labels: np.ndarray, n_landmarks: int) -> np.ndarray:
    """Per-face weight of the module docstring (faces without a landmark: the area term only)."""
    total = float(areas_m2.sum())
    w = areas_m2 / total
    for k in range(n_landmarks):
        faces = labels == k
        area = float(areas_m2[faces].sum())
        if area > 0:
            w[faces] += areas_m2[faces] / area
    return w


def fractions(
    covered: np.ndarray, areas_m2: np.ndarray, labels: np.ndarray, n_landmarks: int
) -> tuple[float, list[float]]:
    """Covered area fraction, total and per landmark."""
    total = float(areas_m2[covered].sum() / areas_m2.sum())
    per = []
    for k in range(n_landmarks):
        f = labels == k
        a = float(areas_m2[f].sum())
        per.append(float(areas_m2[f & covered].sum() / a) if a > 0 else 1.0)
    return total, per


def greedy_cover(
    faces_of: Callable[[int], np.ndarray],
    n_views: int,
    areas_m2: np.ndarray,
    labels: np.ndarray,
    n_landmarks: int,
    targets: CoverTargets = CoverTargets(),
    *,
    preference: np.ndarray | None = None,
    admit: Callable[[int], tuple[bool, int | None, np.ndarray | None]] | None = None,
    already: np.ndarray | None = None,
) -> CoverResult:
    """Choose views (module docstring).

    Args:
        faces_of: View index → the faces it sees.
        n_views: Number of candidate views.
        areas_m2, labels, n_landmarks: The mucosa's faces.
        targets: Stopping rule.
        preference: (n_views,) positive factor on each view's gain (e.g. from w), or None.
        admit: View index → (accepted, replacement id or None, replacement's faces or None).
            A replacement is chosen instead of the view when it still gains.
        already: Faces covered before the cover starts (what has been seen), or None.
    """
    weight = face_weights(areas_m2, labels, n_landmarks)
    covered = np.zeros(len(areas_m2), bool) if already is None else already.copy()
    pref = np.ones(n_views) if preference is None else np.asarray(preference, dtype=float)
    extra: dict[int, tuple[np.ndarray, float]] = {}  # admitted replacements: faces, preference
    admitted: set[int] = set()
    progress = _Progress(covered, areas_m2, labels, n_landmarks)

    def faces(i: int) -> np.ndarray:
        return extra[i][0] if i in extra else faces_of(i)

    def gain(i: int) -> float:
        f = faces(i)
        return (extra[i][1] if i in extra else pref[i]) * float(weight[f[~covered[f]]].sum())

    heap = [(-gain(i), i) for i in range(n_views)]
    heapq.heapify(heap)
    chosen: list[int] = []
    refused: list[int] = []
    while heap and len(chosen) < targets.max_views:
        if progress.total >= targets.total and progress.worst_landmark >= targets.landmark:
            break
        _, i = heapq.heappop(heap)
        g = gain(i)
        if heap and g < -heap[0][0] - 1e-12:  # stale: back in with its current gain
            heapq.heappush(heap, (-g, i))
            continue
        if g < targets.min_gain:  # the best there is adds (almost) nothing
            break
        if admit is not None and i not in admitted:
            ok, replacement, new_faces = admit(i)
            if not ok:
                refused.append(i)
                continue
            if replacement is not None:  # the pose the arm reaches instead: score it anew
                extra[replacement] = (np.asarray(new_faces, dtype=np.int64), pref[i])
                admitted.add(replacement)
                heapq.heappush(heap, (-gain(replacement), replacement))
                continue
            admitted.add(i)
        chosen.append(i)
        progress.add(faces(i))
    return CoverResult(chosen, covered, refused)


class _Progress:
    """Covered area, total and per landmark, kept up to date as faces are added."""

    def __init__(self, covered, areas_m2, labels, n_landmarks) -> None:
        self.covered, self.areas, self.labels = covered, areas_m2, labels
        self.area_total = float(areas_m2.sum())
        self.area_lm = np.array([areas_m2[labels == k].sum() for k in range(n_landmarks)])
        self.seen_lm = np.array(
            [areas_m2[(labels == k) & covered].sum() for k in range(n_landmarks)]
        )
        self.seen = float(areas_m2[covered].sum())

    def add(self, faces: np.ndarray) -> None:
        new = faces[~self.covered[faces]]
        self.covered[new] = True
        self.seen += float(self.areas[new].sum())
        lab = self.labels[new]
        ok = lab >= 0
        np.add.at(self.seen_lm, lab[ok], self.areas[new][ok])

    @property
    def total(self) -> float:
        return self.seen / self.area_total

    @property
    def worst_landmark(self) -> float:
        has = self.area_lm > 0
        return float((self.seen_lm[has] / self.area_lm[has]).min()) if has.any() else 1.0
