"""The scenes' workspaces and the gate: targets inside the stomach with room for the capsule,
the magnet outside the body; reasons name the landmark and the distance."""

from __future__ import annotations

import dataclasses
import re

import igl
import numpy as np
import pytest

from sim.anatomy import Landmark, default_stomach
from sim.gate import GateCode, GateLimits, default_predictor, judge_hold
from sim.scene import Scene, scene_setup
from sim.simulation import Simulation, SimulationConfig
from sim.workspace import StomachWorkspace, ViolationKind

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def stomach(params):
    return scene_setup(Scene.STOMACH, params)


def _number_mm(reason: str, before: str) -> float:
    return float(re.search(r"([0-9.]+) mm " + before, reason).group(1))


def test_home_and_the_body_accept_targets(stomach) -> None:
    ws = stomach.workspace
    assert ws.check_target(stomach.home_m) is None
    # Points 15 mm inside the wall of each large landmark are accepted too.
    mesh = default_stomach()
    centroids = mesh.vertices_m[mesh.faces].mean(axis=1)
    normals = mesh.trimesh().face_normals
    for lm in (Landmark.BODY, Landmark.FUNDUS, Landmark.ANTRUM):
        ids = mesh.faces_of(lm)[:: max(1, len(mesh.faces_of(lm)) // 50)]
        inside = centroids[ids] - 0.015 * normals[ids]
        refused = [ws.check_target(p) for p in inside]
        assert sum(v is not None for v in refused) <= 0.1 * len(ids)  # folds may come closer


def test_outside_targets_name_the_nearest_landmark_and_distance(stomach) -> None:
    ws = stomach.workspace
    mesh = default_stomach()
    for lm in (Landmark.FUNDUS, Landmark.ANTRUM, Landmark.BODY):
        face = mesh.faces_of(lm)[len(mesh.faces_of(lm)) // 2]
        tri = mesh.vertices_m[mesh.faces[face]]
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        p = tri.mean(axis=0) + 0.02 * n / np.linalg.norm(n)  # 20 mm outside that face
        v = ws.check_target(p)
        assert v is not None and v.kind is ViolationKind.TARGET_OUTSIDE
        assert v.landmark is lm and lm.value in v.reason
        exact = igl.signed_distance(
            p[None], mesh.vertices_m, mesh.faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
        )[0][0]
        assert exact > 0.01
        assert _number_mm(v.reason, "beyond") == pytest.approx(exact * 1e3, abs=0.1)
        assert v.distance_m == pytest.approx(-exact, abs=1e-9)


def test_targets_too_close_to_the_wall_are_refused_with_the_room_needed(stomach, params) -> None:
    ws = stomach.workspace
    mesh = default_stomach()
    face = mesh.faces_of(Landmark.BODY)[100]
    tri = mesh.vertices_m[mesh.faces[face]]
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    n /= np.linalg.norm(n)
    need = params.capsule.diameter_m / 2 + 0.003
    close = tri.mean(axis=0) - 0.5 * need * n
    v = ws.check_target(close)
    assert v is not None and v.kind is ViolationKind.TARGET_AT_WALL
    assert "body" in v.reason and f"{need * 1e3:.1f} mm" in v.reason
    assert 0.0 < v.distance_m < need


def test_the_magnet_is_refused_inside_and_near_the_body(stomach) -> None:
    ws, env = stomach.workspace, stomach.envelope
    above = stomach.home_m + np.array([0.0, 0.0, 0.25])  # the hover: far above the skin
    assert ws.check_magnet(above) is None
    skin_z = env.centre_m[2] + env.semi_axes_m[2]
    for z, where in ((skin_z - 0.01, "inside the body"), (skin_z + 0.01, "from the skin")):
        v = ws.check_magnet(np.array([*stomach.home_m[:2], z]))
        assert v is not None and v.kind is ViolationKind.MAGNET_INSIDE
        assert where in v.reason and v.landmark is not None and v.landmark.value in v.reason
    # The skin lies above the stomach's top: the magnet can never touch the stomach.
    assert skin_z > default_stomach().vertices_m[:, 2].max() + 0.03


def test_the_gate_refuses_outside_targets_in_the_stomach_and_accepts_home(
    arm, params, stomach
) -> None:
    sim = Simulation(params, SimulationConfig(scene=Scene.STOMACH), arm)
    home = sim.gate_target(stomach.home_m, DOWN)
    assert home.accepted, home.reason
    out = sim.gate_target(stomach.home_m + np.array([0.0, 0.0, 0.09]), DOWN)
    assert not out.accepted and out.code is GateCode.OUT_OF_TANK
    assert "outside the stomach" in out.reason and "mm beyond the wall of the" in out.reason
    # The same point is inside the tank.
    tank = Simulation(params, SimulationConfig(scene=Scene.TANK), arm)
    assert tank.config.gate.workspace.check_target(stomach.home_m + [0.0, 0.0, 0.05]) is None


def test_the_gate_refuses_a_magnet_pose_inside_the_body(arm, params, stomach) -> None:
    """With the skin raised above the hover pose's magnet (an obese patient), holding home
    needs the magnet inside the body: the gate says so, with the distance."""
    env = dataclasses.replace(
        stomach.envelope,
        centre_m=stomach.envelope.centre_m + np.array([0.0, 0.0, 0.30]),
        semi_axes_m=stomach.envelope.semi_axes_m + np.array([0.0, 0.0, 0.30]),
    )
    ws = StomachWorkspace(stomach.stomach, stomach.workspace.grid, env, 0.0055, 0.003, 0.0224, 0.02)
    limits = GateLimits(workspace=ws)
    sim = Simulation(params, SimulationConfig(scene=Scene.STOMACH), arm)
    d = judge_hold(default_predictor(arm, params), limits, sim.servo.q_rad, sim.setup.home_m, DOWN)
    assert not d.accepted and d.code is GateCode.TOO_CLOSE
    assert "inside the body" in d.reason and d.w_predicted is not None


def test_a_preset_that_leaves_the_stomach_is_found_and_one_that_fits_is_not(arm, params) -> None:
    from sim.scenario.maneuvers import ManeuverName
    from sim.scenario.presets import make_maneuver

    sim = Simulation(params, SimulationConfig(scene=Scene.STOMACH), arm)
    raster = make_maneuver(ManeuverName.RASTER, arm, params)
    v = sim.check_preset(raster)
    assert not v.accepted and v.code is GateCode.OUT_OF_TANK and "wall of the" in v.reason
    heading = make_maneuver(ManeuverName.HEADING, arm, params)
    assert sim.check_preset(heading).accepted
    # In the tank, the raster fits.
    tank = Simulation(params, SimulationConfig(scene=Scene.TANK), arm)
    assert tank.check_preset(raster).accepted


def test_the_scene_is_fixed_for_a_simulation(arm, params) -> None:
    from sim.errors import InvalidInputError

    sim = Simulation(params, SimulationConfig(scene=Scene.STOMACH), arm)
    with pytest.raises(InvalidInputError, match="scene"):
        sim.reconfigure(scene=Scene.TANK)
    # A new gate threshold keeps the stomach's workspace.
    sim.reconfigure(gate=dataclasses.replace(GateLimits(), w_threshold=3.0))
    assert isinstance(sim.config.gate.workspace, StomachWorkspace)
