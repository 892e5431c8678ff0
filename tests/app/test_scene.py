"""Scene geometry: the URDF's meshes resolve, simplification keeps the shape, helpers are right."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
import viser

from app.scene import (
    CAMERA_FOV_DEG,
    ConsoleScene,
    box_edges,
    fov_cone,
    load_urdf,
    rotation_from_wxyz,
    simplify,
)
from sim.frames import quaternion_z_to
from sim.params import Params
from tests.server.test_protocol import example_state
from tests.server.test_zenoh_config import free_port


@pytest.fixture(scope="module")
def urdf(params: Params):
    return load_urdf(params)


def test_urdf_meshes_resolve_and_are_simplified(urdf, params: Params) -> None:
    assert len(urdf.actuated_joint_names) == 6
    faces = sum(len(g.faces) for g in urdf.scene.geometry.values())
    assert 3_000 < faces < 10_000  # the full visual meshes have about 96 k


def test_simplify_keeps_the_bounds() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    coarse = simplify(sphere, 0.01)
    assert len(coarse.faces) < len(sphere.faces) / 4
    np.testing.assert_allclose(coarse.bounds, sphere.bounds, atol=0.01)


def test_simplify_keeps_edges_and_faces_sharp() -> None:
    # A finely meshed cube, clustered coarsely: each cell's vertex sits on the cube's surface
    # (its corners and edges included), not inside it as the cell's mean would.
    cube = trimesh.creation.box(extents=(0.1, 0.1, 0.1)).subdivide().subdivide().subdivide()
    coarse = simplify(cube, 0.03)
    assert len(coarse.faces) < len(cube.faces) / 4
    depth = 0.05 - np.abs(coarse.vertices).max(axis=1)  # distance inside the surface
    assert np.abs(depth).max() < 1e-4
    np.testing.assert_allclose(coarse.bounds, cube.bounds, atol=1e-4)


def test_fov_cone_has_the_camera_angle() -> None:
    cone = fov_cone(0.012, CAMERA_FOV_DEG, 0.025)
    apex = cone.vertices[np.argmin(cone.vertices[:, 2])]
    np.testing.assert_allclose(apex, [0.0, 0.0, 0.012], atol=1e-9)
    rim = cone.vertices[np.argmax(np.linalg.norm(cone.vertices[:, :2], axis=1))]
    half = math.degrees(math.atan2(np.linalg.norm(rim[:2]), rim[2] - 0.012))
    assert half == pytest.approx(CAMERA_FOV_DEG / 2, abs=0.5)


def test_rotation_from_wxyz_matches_quaternion_z_to() -> None:
    d = np.array([0.3, -0.4, 0.866])
    d /= np.linalg.norm(d)
    np.testing.assert_allclose(rotation_from_wxyz(quaternion_z_to(d))[:, 2], d, atol=1e-12)


def test_envelope_lines_lie_on_the_envelope() -> None:
    from app.scene import envelope_lines
    from sim.anatomy import default_stomach
    from sim.scene import body_envelope

    env = body_envelope(default_stomach())
    lines = envelope_lines(env)
    assert lines.shape[1:] == (2, 3) and len(lines) > 400
    np.testing.assert_allclose(env.implicit(lines.reshape(-1, 3)), 0.0, atol=1e-9)


def test_box_edges() -> None:
    edges = box_edges(np.zeros(3), np.array([2.0, 2.0, 2.0]))
    assert edges.shape == (12, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1), 2.0)


def test_scene_applies_a_state(urdf, params: Params) -> None:
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scene = ConsoleScene(server, params, urdf)
        state = example_state()
        scene.update(state)
        np.testing.assert_allclose(scene.capsule.position, state.capsule_position, atol=1e-4)
        # the full orientation (roll included), not the heading's shortest arc
        np.testing.assert_allclose(scene.capsule.wxyz, state.capsule_orientation, atol=1e-4)
        np.testing.assert_allclose(scene.gizmo.position, state.target_position, atol=1e-4)
        np.testing.assert_allclose(
            scene.forces.points[0, 1] - scene.forces.points[0, 0],
            30.0 * np.asarray(state.force_magnetic),
            atol=1e-6,
        )
        assert scene.field_lines.points.shape[0] == scene.field_lines_settings.n_segments
    finally:
        server.stop()


def test_a_stomach_state_shows_the_stomach_and_its_body_and_hides_the_tank(
    urdf, params: Params
) -> None:
    import msgspec

    from sim.anatomy import LANDMARKS, default_stomach
    from sim.scene import Scene

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scene = ConsoleScene(server, params, urdf)
        tank_state = example_state()
        scene.update(tank_state)
        assert scene.shown_scene is Scene.TANK and all(n.visible for n in scene._tank_nodes)
        scene.update(msgspec.structs.replace(tank_state, scene=Scene.STOMACH))
        assert scene.shown_scene is Scene.STOMACH
        assert not any(n.visible for n in scene._tank_nodes)
        nodes = scene._stomach_nodes
        assert len(nodes) == len(LANDMARKS) + 1 and all(n.visible for n in nodes)
        # One translucent shell per landmark, together the phantom's extent; the envelope last.
        shells = nodes[: len(LANDMARKS)]
        assert all(0.0 < n.opacity < 0.5 for n in shells)
        drawn = np.vstack([n.vertices for n in shells])
        np.testing.assert_allclose(
            drawn.min(axis=0), default_stomach().vertices_m.min(axis=0), atol=2e-3
        )
        np.testing.assert_allclose(
            drawn.max(axis=0), default_stomach().vertices_m.max(axis=0), atol=2e-3
        )
        assert sum(len(n.faces) for n in shells) <= 9000
        skin = nodes[-1].points.reshape(-1, 3)  # the envelope's contour lines enclose it
        assert (skin.max(axis=0) > drawn.max(axis=0)).all()
        assert (skin.min(axis=0)[[0, 2]] < drawn.min(axis=0)[[0, 2]]).all()
        # And back.
        scene.update(tank_state)
        assert all(n.visible for n in scene._tank_nodes) and not any(n.visible for n in nodes)
    finally:
        server.stop()


def test_the_drills_target_is_drawn_labelled_and_hidden_when_done(urdf, params: Params) -> None:
    import msgspec

    from app.drill_target import LABEL_RISE_M
    from server import protocol as proto
    from sim.training.drills import COMPASS_TOLERANCE_M, DrillName

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scene = ConsoleScene(server, params, urdf)
        state = example_state()
        scene.update(state)
        assert state.drill is None and scene.drill_target.sphere is None
        north = (0.45, 0.075, -0.2)
        drill = proto.DrillStatus(
            name=DrillName.COMPASS, trainee="t", seed=0, elapsed_s=1.0, limit_s=60.0,
            found=0, total=4, target_position=north, done=False, passed=None,
            target_label="N",
        )  # fmt: skip
        scene.update(msgspec.structs.replace(state, drill=drill))
        sphere = scene.drill_target.sphere
        assert sphere is not None and sphere.radius == COMPASS_TOLERANCE_M
        np.testing.assert_allclose(sphere.position, north)
        label = scene.drill_target.label
        assert label.visible and label.text == "N"
        np.testing.assert_allclose(label.position, np.add(north, (0.0, 0.0, LABEL_RISE_M)))
        east = msgspec.structs.replace(drill, target_position=(0.525, 0.0, -0.2), found=1,
                                       target_label="E")  # fmt: skip
        scene.update(msgspec.structs.replace(state, drill=east))
        np.testing.assert_allclose(scene.drill_target.sphere.position, east.target_position)
        assert scene.drill_target.label.text == "E"
        done = msgspec.structs.replace(east, target_position=None, target_label=None, done=True)
        scene.update(msgspec.structs.replace(state, drill=done))
        assert scene.drill_target.sphere is None and not scene.drill_target.label.visible
    finally:
        server.stop()
