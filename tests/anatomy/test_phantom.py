"""The stomach phantom: closed, anatomically sized, every face labelled, reproducible."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from sim.anatomy import (
    LANDMARKS,
    Landmark,
    StomachMesh,
    StomachShape,
    default_stomach,
    generate_stomach,
    stomach_anchor_m,
)
from sim.anatomy.assets import STOMACH_DIR
from sim.errors import OutOfRangeError

ROOT = Path(__file__).resolve().parents[2]
#: Issue 12: a water-distended stomach of 0.8–1.5 L.
VOLUME_RANGE_L = (0.8, 1.5)
#: Issue 12: ≈ 250–300 mm, along the convex margin from the cardia over the fundus to the pylorus.
GREATER_CURVATURE_RANGE_MM = (250.0, 300.0)
#: Share of the mucosa per landmark (of the total area).
AREA_FRACTION_RANGES = {
    Landmark.CARDIA: (0.02, 0.06),
    Landmark.FUNDUS: (0.08, 0.25),
    Landmark.BODY: (0.35, 0.65),
    Landmark.ANGULUS: (0.01, 0.06),
    Landmark.ANTRUM: (0.15, 0.35),
    Landmark.PYLORUS: (0.01, 0.05),
}


@pytest.fixture(scope="module")
def shipped() -> StomachMesh:
    return default_stomach()


@pytest.fixture(scope="module")
def fresh() -> StomachMesh:
    return generate_stomach(StomachShape.variant(0), stomach_anchor_m())


@pytest.fixture(scope="module")
def variant(tmp_path_factory) -> StomachMesh:
    """Seed 3 through the command line, read back from its files."""
    out = tmp_path_factory.mktemp("variant")
    cmd = [sys.executable, "-m", "sim.anatomy", "stomach", "--out", str(out), "--seed", "3"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    mesh = StomachMesh.load(out)
    assert printed["faces"] == len(mesh.faces)
    return mesh


def _check_geometry(mesh: StomachMesh) -> None:
    tm = trimesh.Trimesh(mesh.vertices_m, mesh.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.is_volume
    assert tm.volume > 0.0  # outward normals
    assert len(tm.split(only_watertight=False)) == 1
    assert 10_000 <= len(tm.faces) <= 40_000
    lo, hi = VOLUME_RANGE_L
    assert lo <= tm.volume * 1e3 <= hi
    lo, hi = GREATER_CURVATURE_RANGE_MM
    assert lo <= mesh.stats["greater_curvature_mm"] <= hi
    areas = tm.area_faces
    for landmark, (lo, hi) in AREA_FRACTION_RANGES.items():
        share = areas[mesh.faces_of(landmark)].sum() / areas.sum()
        assert lo <= share <= hi, (landmark, share)


def test_shipped_phantom_is_closed_sized_and_labelled(shipped: StomachMesh) -> None:
    _check_geometry(shipped)
    assert shipped.face_landmarks.shape == (len(shipped.faces),)
    assert set(np.unique(shipped.face_landmarks)) == set(range(len(LANDMARKS)))


def test_a_seeded_variant_differs_and_stays_in_range(
    variant: StomachMesh, shipped: StomachMesh
) -> None:
    _check_geometry(variant)
    assert variant.shape != shipped.shape
    assert abs(variant.stats["volume_l"] - shipped.stats["volume_l"]) > 0.01


def test_shipped_files_equal_a_fresh_generation(shipped: StomachMesh, fresh: StomachMesh) -> None:
    assert np.array_equal(shipped.faces, fresh.faces)
    assert np.array_equal(shipped.face_landmarks, fresh.face_landmarks)
    # The PLY holds float32 vertices.
    assert np.abs(shipped.vertices_m - fresh.vertices_m).max() < 1e-7
    assert shipped.stats == pytest.approx(fresh.stats, rel=1e-5)


def test_landmarks_lie_where_anatomy_puts_them(shipped: StomachMesh) -> None:
    """Fundus above the cardia, pylorus to the patient's right (−x) of the body, antrum below
    the body's top, cardia faces around the junction."""
    centroids = shipped.vertices_m[shipped.faces].mean(axis=1)

    def mean(lm: Landmark) -> np.ndarray:
        return centroids[shipped.faces_of(lm)].mean(axis=0)

    assert mean(Landmark.FUNDUS)[1] > shipped.cardia_m[1]
    assert mean(Landmark.FUNDUS)[1] > mean(Landmark.BODY)[1] > mean(Landmark.ANTRUM)[1]
    assert mean(Landmark.PYLORUS)[0] < mean(Landmark.BODY)[0]
    assert np.linalg.norm(mean(Landmark.CARDIA) - shipped.cardia_m) < 0.03
    # The home point is inside, with room for the capsule all round.
    tm = shipped.trimesh()
    assert tm.contains([shipped.home_m])[0]
    assert trimesh.proximity.closest_point(tm, [shipped.home_m])[1][0] > 0.025


def test_home_point_is_the_tank_centre(shipped: StomachMesh, params) -> None:
    assert shipped.home_m == pytest.approx(np.asarray(params.scene.tank_center_m), abs=1e-6)


def test_shape_parameters_are_checked() -> None:
    with pytest.raises(OutOfRangeError, match="scale"):
        StomachShape.variant(0, scale=3.0)
    with pytest.raises(OutOfRangeError, match="seed"):
        StomachShape.variant(-1)
    with pytest.raises(OutOfRangeError, match="overrides"):
        StomachShape.variant(0, colour=1.0)


def test_missing_files_name_the_generator(tmp_path: Path) -> None:
    from sim.errors import ParameterFileError

    with pytest.raises(ParameterFileError, match="sim.anatomy"):
        StomachMesh.load(tmp_path)


def test_the_command_line_refuses_a_bad_option(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "sim.anatomy", "stomach", "--out", str(tmp_path)]
    done = subprocess.run(
        [*cmd, "--depth-ratio", "9"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2 and "depth_ratio" in done.stderr
    assert not (tmp_path / "stomach.ply").exists()


def test_shipped_directory_holds_only_small_files() -> None:
    sizes = {p.name: p.stat().st_size for p in STOMACH_DIR.iterdir() if p.suffix != ".npz"}
    assert set(sizes) == {"stomach.ply", "stomach_labels.npy", "stomach.json"}
    assert sum(sizes.values()) < 1_500_000
