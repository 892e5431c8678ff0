"""The weighted greedy cover: completes small landmarks, follows the gate's admissions."""

from __future__ import annotations

import numpy as np

from sim.scenario.exam.cover import CoverTargets, fractions, greedy_cover


def _instance():
    """100 unit faces: landmark 0 = faces 0..89, landmark 1 = faces 90..99."""
    areas = np.ones(100)
    labels = np.array([0] * 90 + [1] * 10)
    views = [np.arange(0, 60), np.arange(60, 90), np.arange(90, 100), np.arange(50, 70)]
    return areas, labels, views


def test_landmark_weights_complete_the_small_landmark_first() -> None:
    areas, labels, views = _instance()
    got = greedy_cover(views.__getitem__, 4, areas, labels, 2, CoverTargets(max_views=2))
    assert got.chosen == [0, 2]  # by area alone the second pick would be view 1 (30 > 10)
    total, per = fractions(got.covered, areas, labels, 2)
    assert per[1] == 1.0 and total == 0.7


def test_refused_views_are_skipped_and_replacements_scored() -> None:
    areas, labels, views = _instance()
    calls = []

    def admit(i):
        calls.append(i)
        if i == 0:
            return False, None, None
        if i == 2:  # the arm reaches only half of what was wished
            return True, 99, np.arange(90, 95)
        return True, None, None

    got = greedy_cover(views.__getitem__, 4, areas, labels, 2, CoverTargets(total=1.0), admit=admit)
    assert 0 in got.refused and 0 not in got.chosen
    assert 99 in got.chosen and 2 not in got.chosen
    assert got.covered[90:95].all() and not got.covered[95:].any()
    assert not got.covered[:50].any()  # only view 0 saw those


def test_lazy_greedy_equals_plain_greedy_on_random_instances() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        n_faces, n_views = 300, 60
        areas = rng.uniform(0.5, 2.0, n_faces)
        labels = rng.integers(-1, 3, n_faces)
        views = [np.unique(rng.integers(0, n_faces, rng.integers(5, 40))) for _ in range(n_views)]
        targets = CoverTargets(total=1.0, landmark=1.0, max_views=12, min_gain=1e-12)
        got = greedy_cover(views.__getitem__, n_views, areas, labels, 3, targets)
        # plain greedy with the same weights
        from sim.scenario.exam.cover import face_weights

        w = face_weights(areas, labels, 3)
        covered = np.zeros(n_faces, bool)
        plain = []
        for _ in range(12):
            gains = [w[v[~covered[v]]].sum() for v in views]
            best = int(np.argmax(gains))
            if gains[best] <= 1e-12:
                break
            plain.append(best)
            covered[views[best]] = True
        assert got.chosen == plain


def test_cover_starts_from_what_was_seen() -> None:
    areas, labels, views = _instance()
    already = np.zeros(100, bool)
    already[:60] = True
    got = greedy_cover(
        views.__getitem__, 4, areas, labels, 2, CoverTargets(total=1.0), already=already
    )
    assert 0 not in got.chosen and got.covered.all()
