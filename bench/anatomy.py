"""Figures of the stomach phantom: its geometry, how long it takes to build, how exact its
distance grid is, and what a plant step costs against its wall."""

from __future__ import annotations

import time

import igl
import numpy as np

from bench.timing import median_us
from sim.anatomy import StomachShape, default_stomach, generate_stomach, stomach_anchor_m
from sim.anatomy.assets import stomach_sdf
from sim.params import load_params
from sim.plant.capsule import CapsulePlant
from sim.scene import Scene, scene_setup

KEYS = {
    "stomach_faces": "faces of the shipped stomach phantom",
    "stomach_volume_l": "its volume [L] (issue 12: 0.8–1.5)",
    "stomach_greater_curvature_mm": "its greater curvature, cardia over the fundus to the "
    "pylorus [mm] (issue 12: ≈ 250–300)",
    "stomach_generate_s": "generating the phantom, seed 0 [s]",
    "stomach_sdf_build_s": "building its distance grid, uncached [s]",
    "stomach_sdf_error_mm_max": "grid vs libigl's exact distance, contact band, max [mm] (≤ 0.5)",
    "stomach_sdf_error_mm_p99": "the same, 99th percentile [mm]",
    "stomach_sdf_lookup_us_p50": "one grid lookup through the checked Python API [µs]",
    "plant_step_us_stomach_wall_p50": "one 1 kHz plant step, capsule resting on the wall [µs]",
    "plant_step_us_stomach_free_p50": "one plant step, sinking in the body's lumen [µs]",
}

#: The contact band of the accuracy figure: within this of the wall inside, or just outside [m].
BAND_INSIDE_M, BAND_OUTSIDE_M = 0.009, 0.002


def run() -> dict[str, float]:
    mesh = default_stomach()
    figures: dict[str, float] = {
        "stomach_faces": float(len(mesh.faces)),
        "stomach_volume_l": mesh.stats["volume_l"],
        "stomach_greater_curvature_mm": mesh.stats["greater_curvature_mm"],
    }
    start = time.perf_counter()
    generate_stomach(StomachShape.variant(0), stomach_anchor_m())
    figures["stomach_generate_s"] = time.perf_counter() - start
    start = time.perf_counter()
    grid = stomach_sdf(mesh)  # uncached
    figures["stomach_sdf_build_s"] = time.perf_counter() - start

    rng = np.random.default_rng(0)
    pts = rng.uniform(mesh.vertices_m.min(0), mesh.vertices_m.max(0), (200_000, 3))
    exact = igl.signed_distance(
        pts, mesh.vertices_m, mesh.faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    )[0]
    band = (exact > -BAND_INSIDE_M) & (exact < BAND_OUTSIDE_M)
    error = np.abs(grid.distance_m(pts[band]) - exact[band])
    figures["stomach_sdf_error_mm_max"] = float(error.max() * 1e3)
    figures["stomach_sdf_error_mm_p99"] = float(np.quantile(error, 0.99) * 1e3)
    figures["stomach_sdf_lookup_us_p50"] = median_us(lambda: grid.distance_m(mesh.home_m))

    params = load_params()
    plant = CapsulePlant(params, walls=scene_setup(Scene.STOMACH, params).walls)
    plant.reset()  # resting on the wall below home: contacts every step
    plant.step(None, 500)
    figures["plant_step_us_stomach_wall_p50"] = median_us(lambda: plant.step(None))
    plant.reset(mesh.home_m)  # sinking freely in the middle of the body
    figures["plant_step_us_stomach_free_p50"] = median_us(lambda: plant.step(None), batches=5)
    return figures
