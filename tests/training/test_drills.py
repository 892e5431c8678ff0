"""The drills: the compass's targets and dwell, the numbers' sighting rule (field of view,
distance, a fold in front), their markers on the phantom, the landmarks' coverage, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from sim.anatomy import LANDMARKS, Landmark
from sim.camera import MucosaScene
from sim.errors import InvalidInputError, OutOfRangeError
from sim.frames import quaternion_z_to
from sim.params import load_params
from sim.training.drills import (
    COMPASS_RADIUS_M,
    CompassDrill,
    DrillName,
    NumbersDrill,
    drill_spec,
    make_drill,
)
from sim.training.markers import Marker, sighted

DT = 0.04  # the control period [s]
UP = np.array([1.0, 0.0, 0.0, 0.0])


def run(drill, poses, t0: float = 0.0):
    """Feed ``poses`` (position, orientation) one control period apart; the last progress."""
    progress = None
    for k, (p, q) in enumerate(poses):
        progress = drill.update(t0 + k * DT, p, q)
    return progress


def hold(position, seconds: float, orientation=UP):
    return [(np.asarray(position, float), orientation)] * (round(seconds / DT) + 1)


# -- compass ------------------------------------------------------------------------------------


def test_compass_targets_lie_75_mm_north_east_south_west_in_a_seeded_order() -> None:
    start = np.array([0.45, 0.0, -0.19])
    orders = {CompassDrill(seed, start).order for seed in range(12)}
    assert len(orders) > 3, "the seed changes the order"
    for seed in range(4):
        d = CompassDrill(seed, start)
        assert sorted(d.order) == ["E", "N", "S", "W"]
        assert CompassDrill(seed, start).order == d.order, "the same seed, the same order"
        offsets = d.targets_m - start
        assert np.allclose(np.linalg.norm(offsets, axis=1), COMPASS_RADIUS_M)
        assert np.allclose(offsets[:, 2], 0.0)
        north = offsets[list(d.order).index("N")]
        east = offsets[list(d.order).index("E")]
        assert north[1] == pytest.approx(COMPASS_RADIUS_M) and east[0] == pytest.approx(0.075)


def test_a_compass_target_is_reached_after_a_second_within_5_mm_and_a_break_restarts_it() -> None:
    start = np.array([0.45, 0.0, -0.19])
    d = CompassDrill(0, start)
    first = d.targets_m[0]
    near = first + [0.004, 0.0, 0.0]
    p = run(d, hold(near, 0.96))
    assert p.found == 0, "0.96 s is not a second"
    p = d.update(1.0, near, UP)
    assert p.found == 1 and p.found_at_s == (pytest.approx(1.0),)
    assert np.allclose(p.target_position_m, d.targets_m[1])
    second = d.targets_m[1]
    poses = hold(second, 0.8) + hold(second + [0.006, 0, 0], 0.04) + hold(second, 0.8)
    p = run(d, poses, t0=1.04)
    assert p.found == 1, "6 mm away breaks the dwell"
    assert not p.done and p.passed is None


def test_compass_passes_when_all_four_are_reached_and_fails_at_the_limit() -> None:
    start = np.array([0.45, 0.0, -0.19])
    d = CompassDrill(3, start)
    poses = [pose for target in d.targets_m for pose in hold(target, 1.2)]
    p = run(d, poses)
    assert p.done and p.passed and p.found == 4 and p.target_position_m is None
    assert p.elapsed_s < 6.0
    again = d.update(p.elapsed_s + 10.0, start, UP)
    assert again.elapsed_s == p.elapsed_s, "a done drill's clock stops"

    slow = CompassDrill(3, start)
    p = run(slow, hold(slow.targets_m[0], 1.2) + hold(start, 70.0))
    assert p.done and p.passed is False and p.found == 1
    assert p.elapsed_s == pytest.approx(60.0)


def test_a_drill_refuses_time_running_backwards_and_bad_names() -> None:
    d = CompassDrill(0, np.zeros(3))
    d.update(5.0, np.zeros(3), UP)
    with pytest.raises(OutOfRangeError):
        d.update(4.0, np.zeros(3), UP)
    with pytest.raises(InvalidInputError):
        drill_spec("juggling")
    with pytest.raises(InvalidInputError):
        CompassDrill(1.5, np.zeros(3))
    assert {s.value for s in DrillName} == {"compass", "numbers", "landmarks"}
    assert drill_spec("numbers").limit_s == 240.0 and drill_spec("landmarks").limit_s == 600.0


# -- numbers: the sighting rule on a box with a fold ------------------------------------------


@pytest.fixture(scope="module")
def box_scene() -> MucosaScene:
    """A closed box 200 × 120 × 120 mm around the origin; a fold (a plate 4 × 30 × 30 mm)
    15 mm in front of the middle of its +x wall."""
    box = trimesh.creation.box(extents=(0.2, 0.12, 0.12)).subdivide_to_size(0.008)
    fold = trimesh.creation.box(extents=(0.004, 0.03, 0.03))
    fold.apply_translation([0.085, 0.0, 0.0])
    return MucosaScene(trimesh.util.concatenate([box, fold]))


def wall_marker(number: int, y: float) -> Marker:
    return Marker(number, np.array([0.1, y, 0.0]), np.array([-1.0, 0.0, 0.0]), Landmark.BODY, 0)


def looking(direction) -> np.ndarray:
    return quaternion_z_to(np.asarray(direction, float))


def test_a_marker_in_view_is_found_after_half_a_second(box_scene: MucosaScene) -> None:
    d = NumbersDrill(0, box_scene, (wall_marker(1, 0.04),), lens_offset_m=0.0)
    lens = [0.07, 0.04, 0.0]  # 30 mm in front of it, looking at it
    p = run(d, hold(lens, 0.44, looking([1, 0, 0])))
    assert p.found == 0, "not yet half a second"
    p = run(d, hold(lens, 0.1, looking([1, 0, 0])), t0=0.48)
    assert p.found == 1 and p.done and p.passed


@pytest.mark.parametrize(
    ("why", "lens", "direction"),
    [
        ("behind the fold", [0.07, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ("outside the field of view", [0.07, 0.04, 0.0], [0.0, 1.0, 0.0]),
        ("25° off the axis", [0.07, 0.04, 0.0], [math.cos(0.436), math.sin(0.436), 0.0]),
        ("45 mm away", [0.055, 0.04, 0.0], [1.0, 0.0, 0.0]),
    ],
)
def test_a_marker_behind_a_fold_outside_the_view_or_too_far_is_not_found(
    box_scene: MucosaScene, why: str, lens, direction
) -> None:
    y = 0.0 if why == "behind the fold" else 0.04
    d = NumbersDrill(0, box_scene, (wall_marker(1, y),), lens_offset_m=0.0)
    p = run(d, hold(lens, 3.0, looking(direction)))
    assert p.found == 0, why


def test_the_sighting_rule_holds_at_its_edges(box_scene: MucosaScene) -> None:
    from sim.camera import camera_pose

    marker = wall_marker(1, 0.04)

    def seen(lens, direction) -> bool:
        return sighted(box_scene, marker, camera_pose(np.array(lens), looking(direction), 0.0))

    a = math.radians(19.0)
    assert seen([0.07, 0.04, 0.0], [math.cos(a), math.sin(a), 0.0])
    assert seen([0.061, 0.04, 0.0], [1.0, 0.0, 0.0]), "39 mm"
    assert not seen([0.059, 0.04, 0.0], [1.0, 0.0, 0.0]), "41 mm"
    unblocked = wall_marker(1, 0.0)
    assert sighted(box_scene, unblocked, camera_pose(np.array([0.09, 0, 0]), looking([1, 0, 0]), 0))


def test_markers_are_found_in_their_order(box_scene: MucosaScene) -> None:
    markers = (wall_marker(1, 0.04), wall_marker(2, -0.04))
    d = NumbersDrill(0, box_scene, markers, lens_offset_m=0.0)
    p = run(d, hold([0.07, -0.04, 0.0], 1.0, looking([1, 0, 0])))
    assert p.found == 0, "number 2 before number 1 does not count"
    p = run(d, hold([0.07, 0.04, 0.0], 0.6, looking([1, 0, 0])), t0=1.04)
    assert p.found == 1 and np.allclose(p.target_position_m, markers[1].position_m)


# -- numbers on the phantom, landmarks -------------------------------------------------------


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def numbers(params):
    return make_drill(DrillName.NUMBERS, 0, params, np.zeros(3))


def test_the_phantoms_markers_cover_every_landmark_and_each_can_be_seen(numbers) -> None:
    markers = numbers.markers
    assert [m.number for m in markers] == list(range(1, 9))
    placed = [m.landmark for m in markers]
    assert set(placed) == set(LANDMARKS), "one in each landmark, the fundus and cardia too"
    positions = np.array([m.position_m for m in markers])
    gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + np.eye(8)
    assert gaps.min() >= 0.015
    for m in markers:  # the square view, 25 mm in front of it
        lens = m.position_m + 0.025 * m.normal
        from sim.camera import camera_pose

        pose = camera_pose(lens, quaternion_z_to(-m.normal), 0.0)
        assert sighted(numbers.scene, m, pose), m
        away = camera_pose(lens, quaternion_z_to(m.normal), 0.0)
        assert not sighted(numbers.scene, m, away)


def test_the_seed_places_the_markers(params, numbers) -> None:
    again = make_drill(DrillName.NUMBERS, 0, params, np.zeros(3))
    other = make_drill(DrillName.NUMBERS, 1, params, np.zeros(3))
    assert [m.face for m in again.markers] == [m.face for m in numbers.markers]
    assert [m.face for m in other.markers] != [m.face for m in numbers.markers]


def test_the_landmarks_drill_counts_coverage_and_fails_a_capsule_that_never_moves(params) -> None:
    from sim.anatomy import default_stomach

    d = make_drill(DrillName.LANDMARKS, 0, params, np.zeros(3))
    home = default_stomach().home_m
    p = d.update(0.0, home, UP)
    assert 0.0 < p.coverage["total"] < 0.5 and p.found < 6
    assert p.target_position_m is not None
    p = d.update(600.0, home, UP)
    assert p.done and p.passed is False
    assert set(p.coverage) == {"total", *(str(lm) for lm in LANDMARKS)}
