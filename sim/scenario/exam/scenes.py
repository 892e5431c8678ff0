"""The exam's stomachs: variant phantoms (cached on disk), their lumens, simulations and planners.

Variant 0 is the shipped phantom (``assets/stomach``); variant v > 0 is
:func:`sim.anatomy.generate_stomach` of :meth:`sim.anatomy.StomachShape.variant` (v), placed
like the default, generated once and cached under :func:`cache_dir` (mesh files and distance
grid). Every run reads the phantom back from the cache, so that a variant is the same bits in
every process whether it generated the files or found them. Negative variants are the stand-in
tube of :mod:`sim.scenario.exam.standin` (the planner's tests).

Building a planner (candidate views, heading atlas, travel graph) takes seconds; the runs of one
variant in one process reuse it (:func:`exam_planner`).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

import numpy as np

from sim.camera import MucosaScene
from sim.errors import OutOfRangeError
from sim.params import Params
from sim.scenario.exam.lumen import CapsuleShape, Lumen
from sim.scenario.exam.planner import ExamPlanner, PlannerSettings

#: Where generated variants are cached (``MAGCAP_CACHE_DIR`` overrides it).
DEFAULT_CACHE_DIR = Path(__file__).resolve().parents[3] / ".cache"


#: Bumped when the candidate views' computation changes (invalidates cached view sets).
VIEWS_FORMAT = 1


def cache_dir() -> Path:
    """The cache directory of generated phantoms."""
    return Path(os.environ.get("MAGCAP_CACHE_DIR", DEFAULT_CACHE_DIR))


def variant_stomach(variant: int, params: Params):
    """(:class:`sim.anatomy.StomachMesh`, :class:`sim.anatomy.DistanceGrid`) of ``variant``."""
    from sim.anatomy import (
        StomachMesh,
        StomachShape,
        default_stomach,
        default_stomach_sdf,
        generate_stomach,
        stomach_anchor_m,
        stomach_sdf,
    )
    from sim.anatomy.generate import GENERATOR_VERSION

    if isinstance(variant, bool) or not isinstance(variant, int) or variant < 0:
        raise OutOfRangeError("variant", variant, "an integer ≥ 0 (0 = the shipped phantom)")
    if variant == 0:
        return default_stomach(), default_stomach_sdf()
    shape = StomachShape.variant(variant)
    key = hashlib.sha1(f"{GENERATOR_VERSION} {shape!r}".encode()).hexdigest()[:12]
    where = cache_dir() / f"stomach-v{variant}-{key}"  # a new construction, a new entry
    name = "stomach"
    if not (where / f"{name}.json").is_file():
        mesh = generate_stomach(shape, stomach_anchor_m(params))
        tmp = where.with_name(f"{where.name}.{os.getpid()}.tmp")
        mesh.save(tmp, name)
        with contextlib.suppress(OSError):  # another process got there first: theirs is equal
            tmp.rename(where)
    mesh = StomachMesh.load(where, name)
    return mesh, stomach_sdf(mesh, where / "stomach_sdf.npz")


def lumen_of(mesh, grid, params: Params) -> Lumen:
    """The lumen of a phantom and its distance grid."""
    from sim.anatomy import LANDMARKS

    scene = MucosaScene(
        mesh.trimesh(), mesh.face_landmarks.astype(np.int32), [str(lm) for lm in LANDMARKS]
    )
    return Lumen(scene, grid.distance_m, CapsuleShape.from_params(params))


def standin_lumen(params: Params) -> Lumen:
    """The stand-in tube's lumen (:mod:`sim.scenario.exam.standin`), around the tank's centre."""
    from sim.scenario.exam.standin import LANDMARK_NAMES, standin_distance_m, standin_stomach

    centre = np.asarray(params.scene.tank_center_m, dtype=float)
    mesh, labels = standin_stomach(centre)
    scene = MucosaScene(mesh, labels, LANDMARK_NAMES)
    return Lumen(scene, lambda p: standin_distance_m(p - centre), CapsuleShape.from_params(params))


def exam_simulation(variant: int, settings, params: Params | None = None):
    """A :class:`sim.simulation.Simulation` in stomach ``variant`` (the tank for the stand-in),
    with the run settings of :class:`sim.experiments.runner.RunSettings`; and its lumen."""
    from dataclasses import replace

    from sim.experiments.runner import simulation_config, simulation_for
    from sim.params import load_params
    from sim.scene import Scene, stomach_setup
    from sim.simulation import Simulation

    params = params or load_params()
    if variant < 0:
        return simulation_for(settings, params), standin_lumen(params)
    mesh, grid = variant_stomach(variant, params)
    config = replace(simulation_config(settings), scene=Scene.STOMACH)
    setup = stomach_setup(mesh, grid, params, magnet_clearance_m=config.gate.magnet_clearance_m)
    return Simulation(params, config, setup=setup), lumen_of(mesh, grid, params)


_PLANNERS: dict = {}


def exam_planner(
    variant: int, sim, lumen: Lumen, settings: PlannerSettings | None = None
) -> ExamPlanner:
    """The planner of ``variant`` for ``sim`` (its params, gate limits and hover), reused by
    later runs of the same variant and settings in this process (one variant at a time)."""
    from sim.arm.model import ArmMagnet

    settings = settings or PlannerSettings()
    q_home = tuple(float(x) for x in sim.q_rad)
    key = (int(variant), settings, q_home, sim.config.gate.w_threshold)
    if key not in _PLANNERS:
        _PLANNERS.clear()  # planners are large
        _PLANNERS[key] = ExamPlanner(
            lumen, ArmMagnet(sim.params), sim.params, sim.config.gate, np.array(q_home), settings,
            view_cache=view_cache_path(lumen, settings, q_home),
        )  # fmt: skip
    return _PLANNERS[key]


def view_cache_path(lumen: Lumen, settings: PlannerSettings, q_home: tuple = ()) -> Path:
    """Where the candidate views of ``lumen`` are cached, keyed by the mesh's content and the
    settings the views depend on (view grid, headings, margin; ``q_home`` does not matter)."""
    mesh = lumen.scene.mesh
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    geometry = (settings.view_spacing_m, settings.n_headings, settings.margin_m)
    h.update(repr((geometry, lumen.capsule, VIEWS_FORMAT)).encode())
    where = cache_dir()
    where.mkdir(parents=True, exist_ok=True)
    return where / f"views-{h.hexdigest()[:20]}.npz"
