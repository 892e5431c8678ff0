"""The 3D scene as Foxglove ``SceneUpdate`` messages: the organ, the bodies, field lines, coverage.

- :func:`static_scene`: the stomach phantom or the tank (the camera's mesh, world frame) and
  the capsule and magnet bodies, each drawn in its own frame (``capsule``, ``magnet``) so that
  the transforms of ``/tf`` move them: sent once (and again to each new live subscriber).
- :func:`field_lines`: the actuator's field lines through the capsule's region (world frame),
  as the console draws them, at a few hertz.
- :func:`coverage_tint`: the faces the camera has seen, tinted over the organ, with each
  coverage report.
"""

from __future__ import annotations

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TriangleListPrimitive,
    Vector3,
)

from server import protocol as proto
from server.foxglove_io.topics import FRAME_CAPSULE, FRAME_MAGNET, FRAME_WORLD
from sim.foxglove_messages import timestamp
from sim.magnetics.field_lines import trace_segments
from sim.params import Params

ORGAN_ID = "organ"
CAPSULE_ID = "capsule"
MAGNET_ID = "magnet"
FIELD_LINES_ID = "field_lines"
COVERAGE_ID = "coverage"

_ORGAN_RGBA = (0.85, 0.55, 0.55, 0.35)
_SEEN_RGBA = (0.2, 0.8, 0.3, 0.6)
_FIELD_RGBA = (0.4, 0.7, 1.0, 0.8)
_HALF_SQRT2 = 0.5 * 2.0**0.5
_IDENTITY_POSE = Pose(
    position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
)


def _color(rgba: tuple[float, float, float, float]) -> Color:
    r, g, b, a = rgba
    return Color(r=r, g=g, b=b, a=a)


class OrganMesh:
    """The organ's vertices as Foxglove points, built once (tens of thousands of objects)."""

    def __init__(self, vertices_m: np.ndarray, faces: np.ndarray, name: str) -> None:
        self.name = name
        self.points = [Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices_m]
        self.faces = np.asarray(faces, dtype=np.int64)
        self.indices = self.faces.ravel().tolist()

    def primitive(self, indices: list[int], rgba) -> TriangleListPrimitive:
        return TriangleListPrimitive(
            pose=_IDENTITY_POSE, points=self.points, color=_color(rgba), indices=indices
        )


def organ_mesh(name: str, params: Params) -> OrganMesh:
    """The mesh the camera sees (the stomach phantom or the tank), in Foxglove's points."""
    from sim.camera.scenes import scene_mesh

    geometry = scene_mesh(name, params)
    return OrganMesh(geometry.mesh.vertices, geometry.mesh.faces, str(name))


def static_scene(organ: OrganMesh | None, params: Params, ns: int) -> SceneUpdate:
    """The organ (world frame; if any) and the capsule and magnet bodies in their frames."""
    stamp = timestamp(ns)
    cap, act = params.capsule, params.actuator
    entities = []
    if organ is not None:
        entities.append(
            SceneEntity(
                timestamp=stamp,
                frame_id=FRAME_WORLD,
                id=ORGAN_ID,
                frame_locked=True,
                triangles=[organ.primitive(organ.indices, _ORGAN_RGBA)],
            )
        )
    capsule = _body(stamp, FRAME_CAPSULE, CAPSULE_ID, cap.diameter_m, cap.length_m,
                    (0.95, 0.85, 0.3, 1.0))  # fmt: skip
    magnet = _body(
        stamp,
        FRAME_MAGNET,
        MAGNET_ID,
        act.diameter_m,
        act.height_m,
        (0.6, 0.6, 0.65, 1.0),
        arrows=[  # the dipole, south to north along the magnet frame's z axis
            ArrowPrimitive(
                pose=Pose(
                    position=Vector3(x=0.0, y=0.0, z=0.0),
                    orientation=Quaternion(x=0.0, y=-_HALF_SQRT2, z=0.0, w=_HALF_SQRT2),
                ),
                shaft_length=act.height_m,
                shaft_diameter=0.004,
                head_length=0.01,
                head_diameter=0.01,
                color=_color((0.9, 0.2, 0.2, 1.0)),
            )
        ],
    )
    return SceneUpdate(entities=[*entities, capsule, magnet])


def _body(
    stamp,
    frame_id: str,
    entity_id: str,
    diameter_m: float,
    length_m: float,
    rgba: tuple[float, float, float, float],
    **more,
) -> SceneEntity:
    """A body drawn as a cylinder along its own frame's z axis (``more``: other primitives)."""
    return SceneEntity(
        timestamp=stamp,
        frame_id=frame_id,
        id=entity_id,
        frame_locked=True,
        cylinders=[
            CylinderPrimitive(
                pose=_IDENTITY_POSE,
                size=Vector3(x=diameter_m, y=diameter_m, z=length_m),
                bottom_scale=1.0,
                top_scale=1.0,
                color=_color(rgba),
            )
        ],
        **more,
    )


def field_lines(state: proto.State, dipole_moment_a_m2: float, ns: int) -> SceneUpdate:
    """The field lines through the capsule's region at one sample (world frame)."""
    m_a = dipole_moment_a_m2 * np.asarray(state.magnet_dipole)
    segments, _ = trace_segments(
        np.asarray(state.capsule_position), np.asarray(state.magnet_position), m_a
    )
    points = [Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in segments.reshape(-1, 3)]
    entity = SceneEntity(
        timestamp=timestamp(ns),
        frame_id=FRAME_WORLD,
        id=FIELD_LINES_ID,
        frame_locked=True,
        lines=[
            LinePrimitive(
                type=LinePrimitiveLineType.LineList,
                pose=_IDENTITY_POSE,
                thickness=2.0,
                scale_invariant=True,
                points=points,
                color=_color(_FIELD_RGBA),
            )
        ],
    )
    return SceneUpdate(entities=[entity])


def coverage_tint(organ: OrganMesh, report: proto.CoverageReport, ns: int) -> SceneUpdate | None:
    """The faces seen so far, tinted over the organ; None when the report is of another mesh."""
    if report.faces != len(organ.faces) or not report.seen:
        return None
    seen = proto.unpack_face_mask(report.seen, report.faces)
    indices = organ.faces[seen].ravel().tolist()
    entity = SceneEntity(
        timestamp=timestamp(ns),
        frame_id=FRAME_WORLD,
        id=COVERAGE_ID,
        frame_locked=True,
        triangles=[organ.primitive(indices, _SEEN_RGBA)],
    )
    return SceneUpdate(entities=[entity])
