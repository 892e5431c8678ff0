"""The 3D view: arm, actuator magnet, the scene (tank, or stomach in its body), capsule (true,
estimated, target), forces, field lines.

Everything here is drawn from :class:`~server.protocol.State` messages plus fixed geometry from
``sim`` (the URDF, the magnet's and capsule's sizes, the tank, the stomach phantom and its body
envelope): the console never sees the controller. The state's ``scene`` says which of the tank
and the stomach to show (the stomach's meshes are loaded the first time it is shown). The scene
is shared by every browser tab (viser's ``server.scene``); what differs per tab lives in
:mod:`app.panel`.

Conventions: world frame = the arm's base frame, z up; the capsule's and the magnet's local z
axes are the heading and the dipole direction (south to north).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
import viser
import yourdfpy

from app.arm_view import ArmView
from app.drill_target import DrillTargetView
from server import protocol as proto
from sim.arm.model import robot_data_dir
from sim.frames import quaternion_z_to, rotation_from_wxyz
from sim.magnetics import field_lines
from sim.params import Params
from sim.scene import Scene

FORCE_SCALE_M_PER_N = 30.0
"""Force arrows: 1 mN is drawn 30 mm long."""
CAMERA_FOV_DEG = 156.0
"""Field of view of the capsule's camera (PillCam SB2, the paper's sec. 1)."""
FOV_CONE_SLANT_M = 0.025
"""Slant length of the translucent field-of-view cone [m] (display only)."""
CAMERA_FRUSTUM_FOV_DEG = 120.0
"""Vertical angle of the drawn camera frustum [deg]: a pinhole frustum cannot open to the
fisheye's 156° (tan 78° ≈ 4.7 flattens it), the cone above shows the full field."""
CAMERA_FRUSTUM_SCALE_M = 0.012
"""Size of the drawn camera frustum [m] (display only)."""
FIELD_LINES_HZ = 10.0
"""Field lines are re-traced at most this often (they follow the magnet)."""
TARGET_SETTLE_S = 1.0
"""After an accepted gizmo drag, the gizmo keeps its pose this long while the state catches up."""

ROBOT_PACKAGE = "example-robot-data"


class Colors:
    """RGB colours of the scene (one place, so that the legend and the scene agree)."""

    NORTH = (210, 40, 40)
    SOUTH = (40, 90, 220)
    DIPOLE = (250, 200, 40)
    TANK = (120, 190, 255)
    TANK_EDGE = (90, 150, 220)
    CAPSULE = (235, 235, 225)
    CAPSULE_NOSE = (255, 140, 0)
    ROLL_MARK = (30, 30, 30)
    HEADING = (255, 140, 0)
    FOV = (255, 230, 120)
    ESTIMATE = (170, 90, 255)
    TARGET = (40, 200, 90)
    FORCE_MAGNETIC = (230, 50, 50)
    FORCE_WEIGHT = (40, 120, 255)
    FORCE_TOTAL = (255, 210, 0)
    SCALE_BAR = (70, 70, 70)
    FLOOR = (200, 200, 205)
    SKIN = (230, 190, 160)
    #: Mucosa, one subtle shade per landmark (pinks and salmons; the checklist names them).
    LANDMARK = {
        "cardia": (214, 120, 130),
        "fundus": (232, 150, 140),
        "body": (236, 168, 158),
        "angulus": (206, 128, 160),
        "antrum": (238, 182, 146),
        "pylorus": (220, 130, 112),
    }


STOMACH_OPACITY = 0.32
"""The stomach's wall, translucent so that the capsule inside stays visible."""
STOMACH_DISPLAY_FACES = 9000
"""Faces of the stomach as drawn (a coarse copy of the phantom: the view renders in software)."""


def envelope_lines(envelope, rings: int = 9, meridians: int = 12, points: int = 48) -> np.ndarray:
    """(n, 2, 3) segments tracing a body envelope: rings across the body (x–z sections at
    ``rings`` stations along y) and ``meridians`` lines along it, on its surface."""
    c, (a, b, h) = envelope.centre_m, envelope.semi_axes_m
    n, m = envelope.exponent_section, envelope.exponent_length

    def surface(theta: np.ndarray, y: np.ndarray) -> np.ndarray:
        # Points of |x/a|^n + |y/b|^m + |z/h|^n = 1 at section angle θ and height y.
        scale = np.clip(1.0 - np.abs(y / b) ** m, 0.0, None) ** (1.0 / n)
        ct, st = np.cos(theta), np.sin(theta)
        x = a * scale * np.sign(ct) * np.abs(ct) ** (2.0 / n)
        z = h * scale * np.sign(st) * np.abs(st) ** (2.0 / n)
        return np.stack([x, y + 0.0 * x, z], axis=-1) + c

    segments = []
    theta = np.linspace(0.0, 2.0 * np.pi, points + 1)
    for y in np.linspace(-0.9 * b, 0.9 * b, rings):
        ring = surface(theta, np.full_like(theta, y))
        segments.append(np.stack([ring[:-1], ring[1:]], axis=1))
    ys = np.linspace(-0.9 * b, 0.9 * b, points)
    for t in np.linspace(0.0, 2.0 * np.pi, meridians, endpoint=False):
        line = surface(np.full_like(ys, t), ys)
        segments.append(np.stack([line[:-1], line[1:]], axis=1))
    return np.concatenate(segments)


def hex_color(rgb: tuple[int, int, int]) -> str:
    """``#rrggbb`` of an RGB triple (for the panel's legend)."""
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def package_filename_handler(share_dir: Path) -> Callable[[str], str]:
    """A yourdfpy filename handler for ``package://example-robot-data/...`` mesh paths.

    The URDF names its meshes through the ROS package ``example-robot-data``, whose root is the
    share directory of the pip package (which ships data only).
    """
    prefix = f"package://{ROBOT_PACKAGE}/"

    def handler(fname: str) -> str:
        if fname.startswith(prefix):
            return str(share_dir / fname[len(prefix) :])
        return yourdfpy.filename_handler_magic(fname, dir=share_dir)

    return handler


def simplify(mesh: trimesh.Trimesh, cell_m: float) -> trimesh.Trimesh:
    """A coarser copy of ``mesh`` by vertex clustering on a grid of ``cell_m`` [m].

    The UR5's visual meshes have 96 k triangles; a browser rendering in software (SwiftShader,
    no GPU) spends its frame time on them. Each grid cell's vertices become one, placed where
    it best fits the planes of their faces (the cell's quadric error minimum, Lindstrom's
    "out-of-core simplification"), so edges and flat faces stay sharp even with coarse cells:
    at 12 mm about 5 k triangles keep the arm's silhouette. (Quadric decimation would look
    better still but needs a compiled extra; this is numpy only.)
    """
    vertices_in = np.asarray(mesh.vertices, dtype=float)
    faces_in = np.asarray(mesh.faces)
    keys = np.floor(vertices_in / cell_m).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    n = counts.size
    mean = np.zeros((n, 3))
    np.add.at(mean, inverse, vertices_in)
    mean /= counts[:, None]
    # Sum, per cell, the quadrics (n nᵀ, n d) of the planes of the faces at its vertices,
    # weighted by face area; then solve for the point nearest those planes, regularized
    # toward the cell's mean (flat or degenerate cells stay at their mean).
    tri = vertices_in[faces_in]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    normal = cross / np.where(area2 > 0, area2, 1.0)[:, None]
    offset = -np.einsum("ij,ij->i", normal, tri[:, 0])
    a_face = normal[:, :, None] * normal[:, None, :] * area2[:, None, None]
    b_face = normal * (offset * area2)[:, None]
    a_cell = np.zeros((n, 3, 3))
    b_cell = np.zeros((n, 3))
    for corner in range(3):
        np.add.at(a_cell, inverse[faces_in[:, corner]], a_face)
        np.add.at(b_cell, inverse[faces_in[:, corner]], b_face)
    scale = np.trace(a_cell, axis1=1, axis2=2)[:, None, None]
    reg = 1e-3 * np.where(scale > 0, scale, 1.0) * np.eye(3)
    rhs = -b_cell + np.einsum("nij,nj->ni", reg, mean)
    vertices = np.linalg.solve(a_cell + reg, rhs[:, :, None])[:, :, 0]
    # A cell's point stays within about its cell (an ill-conditioned fit must not fly off).
    far = np.linalg.norm(vertices - mean, axis=1) > cell_m
    vertices[far] = mean[far]
    faces = inverse[faces_in]
    keep = (
        (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    )
    faces = faces[keep]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    out = trimesh.Trimesh(vertices, faces[np.sort(first)], process=False)
    material = getattr(mesh.visual, "material", None)
    if material is not None:
        out.visual = trimesh.visual.TextureVisuals(material=material)
    return out


MESH_CELL_M = 0.012
"""Vertex clustering cell of the arm's display meshes [m] (0 keeps the full meshes)."""


def load_urdf(params: Params, mesh_cell_m: float = MESH_CELL_M) -> yourdfpy.URDF:
    """``params``'s arm's URDF (example-robot-data's, or a user's file), its visual meshes
    resolved (and simplified)."""
    share = robot_data_dir()
    urdf = yourdfpy.URDF.load(
        str(share / params.arm.urdf),
        filename_handler=package_filename_handler(share),
        load_meshes=True,
        build_scene_graph=True,
        load_collision_meshes=False,
        build_collision_scene_graph=False,
    )
    if mesh_cell_m > 0.0 and urdf.scene is not None:
        geometry = urdf.scene.geometry
        for name, mesh in list(geometry.items()):
            if isinstance(mesh, trimesh.Trimesh):
                geometry[name] = simplify(mesh, mesh_cell_m)
    return urdf


def fov_cone(tip_z_m: float, fov_deg: float, slant_m: float) -> trimesh.Trimesh:
    """An open cone, apex at ``(0, 0, tip_z_m)``, opening along +z with full angle ``fov_deg``."""
    half = math.radians(fov_deg / 2.0)
    height, radius = slant_m * math.cos(half), slant_m * math.sin(half)
    cone = trimesh.creation.cone(radius=radius, height=height, sections=24)
    # trimesh's cone has its base at z = 0 and apex at z = height: flip it to open forward.
    cone.apply_transform(trimesh.transformations.rotation_matrix(math.pi, [1.0, 0.0, 0.0]))
    cone.apply_translation([0.0, 0.0, tip_z_m + height])
    return cone


def floor_grid(center_xy: np.ndarray, size_m: float, cell_m: float, z_m: float) -> np.ndarray:
    """Line segments of a square grid at height ``z_m``, shape ``(n, 2, 3)``."""
    n = int(round(size_m / cell_m))
    ticks = np.linspace(-size_m / 2, size_m / 2, n + 1)
    cx, cy = float(center_xy[0]), float(center_xy[1])
    lines = [[[cx + t, cy - size_m / 2, z_m], [cx + t, cy + size_m / 2, z_m]] for t in ticks]
    lines += [[[cx - size_m / 2, cy + t, z_m], [cx + size_m / 2, cy + t, z_m]] for t in ticks]
    return np.array(lines)


def box_edges(center: np.ndarray, size: np.ndarray) -> np.ndarray:
    """The 12 edges of an axis-aligned box, shape ``(12, 2, 3)``."""
    lo, hi = center - size / 2, center + size / 2
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return np.array([[corners[a], corners[b]] for a, b in edges])


POSITION_QUANTUM_M = 5e-5
"""Scene positions are rounded to this [m] (invisible, and it spares re-renders)."""


def _set_pose(
    node: viser.SceneNodeHandle, position: Sequence[float], z_axis: Sequence[float]
) -> None:
    """Place ``node`` at ``position`` with its z axis along ``z_axis``, rounded (see above)."""
    node.position = np.round(np.asarray(position) / POSITION_QUANTUM_M) * POSITION_QUANTUM_M
    node.wxyz = np.round(quaternion_z_to(np.asarray(z_axis)), 4)


def _set_pose_wxyz(
    node: viser.SceneNodeHandle, position: Sequence[float], wxyz: Sequence[float]
) -> None:
    """Place ``node`` at ``position`` turned by the quaternion ``wxyz``, rounded (see above)."""
    node.position = np.round(np.asarray(position) / POSITION_QUANTUM_M) * POSITION_QUANTUM_M
    node.wxyz = np.round(np.asarray(wxyz, dtype=float), 4)


@dataclass
class _GizmoState:
    dragging: bool = False
    frozen_until: float = 0.0  # monotonic time before which state must not move the gizmo
    commanded: np.ndarray | None = None  # position the gizmo was dragged to, while pending


TargetDragCallback = Callable[[viser.ClientHandle | None, np.ndarray, np.ndarray], None]


class ConsoleScene:
    """The shared 3D scene; :meth:`update` applies one state.

    Args:
        server: The console's viser server (bound to the console's host).
        params: Geometry (magnet, capsule, tank, URDF path).
        urdf: A loaded URDF (:func:`load_urdf`); loaded here when None.
    """

    def __init__(
        self, server: viser.ViserServer, params: Params, urdf: yourdfpy.URDF | None = None
    ) -> None:
        self.server = server
        self.params = params
        self._lock = threading.Lock()
        self._gizmo_state = _GizmoState()
        self._on_target_drag: list[TargetDragCallback] = []
        self._last_field_lines = 0.0
        self._field_key: tuple[float, ...] | None = None
        self.field_lines_settings = field_lines.FieldLineSettings()
        self.show_field_lines = True
        self.show_forces = True

        scene = server.scene
        scene.set_up_direction("+z")
        # Lighting sized for software rendering (SwiftShader, headless browsers), where each
        # frame's cost is what limits the page: no shadow maps (they double it), no
        # image-based lighting of an environment map, and one directional light instead of
        # viser's default two (every lit pixel pays for each), with a hemisphere light to
        # keep the shaded sides readable.
        scene.configure_default_lights(enabled=False, cast_shadow=False)
        scene.configure_environment_map(None)
        scene.add_light_directional("/light/key", intensity=2.8, position=(0.3, -0.6, 1.0))
        scene.add_light_hemisphere("/light/sky", intensity=1.5)
        self._add_environment()
        self._stomach_nodes: list | None = None  # built the first time the stomach is shown
        self.shown_scene = Scene.TANK
        self.arm = ArmView(server, params, load_urdf, urdf)
        self._add_magnet()
        self._add_capsules()
        self._add_forces()
        self.drill_target = DrillTargetView(server)
        n = self.field_lines_settings.n_segments
        self.field_lines = scene.add_line_segments(
            "/field_lines",
            points=np.zeros((n, 2, 3), dtype=np.float32),
            colors=np.zeros((n, 2, 3), dtype=np.uint8),
            thickness=1.5,
            thickness_units="screen",
            visible=False,
        )

    # ---------------------------------------------------------------------------------------
    # Construction
    # ---------------------------------------------------------------------------------------

    def _add_environment(self) -> None:
        scene = self.server.scene
        centre = np.asarray(self.params.scene.tank_center_m)
        size = np.asarray(self.params.scene.tank_size_m)
        floor_z = float(centre[2] - size[2] / 2)
        # A floor grid of plain line segments: viser's grid shader costs several frames per
        # second in software rendering.
        scene.add_line_segments(
            "/floor",
            points=floor_grid(centre[:2] + [-0.15, 0.0], 1.2, 0.1, floor_z - 0.002).astype(
                np.float32
            ),
            colors=np.array(Colors.FLOOR, dtype=np.uint8),
            thickness=1.0,
            thickness_units="screen",
        )
        # Translucent water, then its edges so that the tank stays readable from any angle.
        water = scene.add_box(
            "/tank/water",
            color=Colors.TANK,
            dimensions=tuple(size),
            position=tuple(centre),
            opacity=0.12,
            # Front faces only: the box is convex, so they cover it from any side, and a
            # double-sided translucent box is drawn twice over a large part of the view.
            side="front",
            cast_shadow=False,
            receive_shadow=False,
        )
        edges = box_edges(centre, size)
        tank_edges = scene.add_line_segments(
            "/tank/edges",
            points=edges.astype(np.float32),
            colors=np.tile(np.array(Colors.TANK_EDGE, dtype=np.uint8), (len(edges), 2, 1)),
            thickness=2.0,
            thickness_units="screen",
        )
        self._tank_nodes = [water, tank_edges]
        # A 1 mN scale bar along the tank's front bottom edge, for the force arrows.
        bar_start = np.array([centre[0] + size[0] / 2 + 0.01, centre[1] - size[1] / 2, floor_z])
        bar = np.array([[bar_start, bar_start + [0.0, 1e-3 * FORCE_SCALE_M_PER_N, 0.0]]])
        scene.add_line_segments(
            "/legend/scale_bar",
            points=bar.astype(np.float32),
            colors=np.tile(np.array(Colors.SCALE_BAR, dtype=np.uint8), (1, 2, 1)),
            thickness=4.0,
            thickness_units="screen",
        )
        scene.add_label(
            "/legend/scale_label",
            "1 mN",
            position=tuple(bar_start + [0.0, 0.0, 0.012]),
            font_screen_scale=0.8,
        )

    def _add_stomach(self) -> list:
        """The stomach (a translucent shell, one node per landmark) and the faint body envelope."""
        from sim.anatomy import LANDMARKS, default_stomach
        from sim.anatomy.coarse import coarse_copy
        from sim.scene import body_envelope

        scene = self.server.scene
        full = default_stomach()
        mesh = coarse_copy(full, STOMACH_DISPLAY_FACES)
        nodes = []
        for i, landmark in enumerate(LANDMARKS):
            faces = mesh.faces[mesh.face_landmarks == i]
            used, inverse = np.unique(faces, return_inverse=True)
            nodes.append(
                scene.add_mesh_simple(
                    f"/stomach/{landmark.value}",
                    mesh.vertices_m[used].astype(np.float32),
                    inverse.reshape(-1, 3).astype(np.uint32),
                    color=Colors.LANDMARK[landmark.value],
                    opacity=STOMACH_OPACITY,
                    flat_shading=False,
                    # Front faces only: from outside, the near shell; the capsule shows through.
                    side="front",
                    cast_shadow=False,
                    receive_shadow=False,
                )
            )
        # The envelope as contour lines: a translucent surface around the stomach would hide
        # it (the browser's depth buffer keeps the nearer, fainter surface).
        rings = envelope_lines(body_envelope(full))
        nodes.append(
            scene.add_line_segments(
                "/stomach/body_envelope",
                points=rings.astype(np.float32),
                colors=np.tile(np.array(Colors.SKIN, dtype=np.uint8), (len(rings), 2, 1)),
                thickness=1.0,
                thickness_units="screen",
            )
        )
        return nodes

    def show_scene(self, scene: Scene) -> None:
        """Show the tank or the stomach (with its body envelope), hide the other."""
        scene = Scene(scene)
        if scene is Scene.STOMACH and self._stomach_nodes is None:
            self._stomach_nodes = self._add_stomach()
        for node in self._tank_nodes:
            node.visible = scene is Scene.TANK
        for node in self._stomach_nodes or []:
            node.visible = scene is Scene.STOMACH
        self.shown_scene = scene

    def _add_magnet(self) -> None:
        scene = self.server.scene
        act = self.params.actuator
        self.magnet = scene.add_frame("/magnet", show_axes=False)
        # Two half-cylinders tell north (the dipole's head, +z) from south.
        for name, color, z in (
            ("north", Colors.NORTH, act.height_m / 4),
            ("south", Colors.SOUTH, -act.height_m / 4),
        ):
            half = trimesh.creation.cylinder(
                radius=act.diameter_m / 2, height=act.height_m / 2, sections=48
            )
            half.apply_translation([0.0, 0.0, z])
            scene.add_mesh_simple(
                f"/magnet/{name}", half.vertices, half.faces, color=color, flat_shading=False
            )
        # Labels on opposite sides and ends, so that they do not overlap from any side.
        offset = act.diameter_m / 2 + 0.008
        for name, text, sign in (("north", "N", 1.0), ("south", "S", -1.0)):
            scene.add_label(
                f"/magnet/{name}/label",
                text,
                position=(0.0, sign * offset, sign * act.height_m / 2),
                anchor="center-center",
            )
        scene.add_arrows(
            "/magnet/dipole",
            points=np.array([[[0.0, 0.0, act.height_m / 2], [0.0, 0.0, act.height_m / 2 + 0.05]]]),
            colors=np.array([Colors.DIPOLE], dtype=np.uint8),
            shaft_radius=0.0025,
            head_radius=0.006,
            head_length=0.012,
        )

    def _capsule_mesh(self) -> trimesh.Trimesh:
        cap = self.params.capsule
        radius = cap.diameter_m / 2
        # 512 triangles: smooth at the size it is seen, and drawn three times (true pose and
        # two ghosts), so it counts in software rendering.
        return trimesh.creation.capsule(
            height=cap.length_m - 2 * radius, radius=radius, count=[16, 16]
        )

    def _add_capsules(self) -> None:
        scene = self.server.scene
        cap = self.params.capsule
        body = self._capsule_mesh()
        tip = cap.length_m / 2

        # The true capsule: body, a nose marking the camera end, heading arrow and FOV cone.
        self.capsule = scene.add_frame("/capsule", show_axes=False)
        scene.add_mesh_simple("/capsule/body", body.vertices, body.faces, color=Colors.CAPSULE)
        nose = trimesh.creation.icosphere(subdivisions=1, radius=cap.diameter_m * 0.3)
        nose.apply_translation([0.0, 0.0, tip - cap.diameter_m * 0.2])
        scene.add_mesh_simple("/capsule/nose", nose.vertices, nose.faces, color=Colors.CAPSULE_NOSE)
        scene.add_arrows(
            "/capsule/heading",
            points=np.array([[[0.0, 0.0, tip], [0.0, 0.0, tip + 0.03]]]),
            colors=np.array([Colors.HEADING], dtype=np.uint8),
            shaft_radius=0.0008,
            head_radius=0.002,
            head_length=0.005,
        )
        # A mark on body −y (the camera image's up): the capsule's roll is visible.
        mark = trimesh.creation.box(
            extents=(cap.diameter_m * 0.25, cap.diameter_m * 0.12, cap.length_m * 0.5)
        )
        mark.apply_translation([0.0, -cap.diameter_m / 2, 0.0])
        scene.add_mesh_simple("/capsule/roll", mark.vertices, mark.faces, color=Colors.ROLL_MARK)
        # The camera's frustum at the lens (viser's frustums look along +z with image y down,
        # the camera's own convention), drawn at the working distance's scale.
        scene.add_camera_frustum(
            "/capsule/camera",
            fov=math.radians(CAMERA_FRUSTUM_FOV_DEG),
            aspect=1.0,
            scale=CAMERA_FRUSTUM_SCALE_M,
            color=Colors.FOV,
            position=(0.0, 0.0, tip),
        )
        cone = fov_cone(tip, CAMERA_FOV_DEG, FOV_CONE_SLANT_M)
        scene.add_mesh_simple(
            "/capsule/fov",
            cone.vertices,
            cone.faces,
            color=Colors.FOV,
            opacity=0.18,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )

        # The localization estimate: a ghost.
        self.estimate = scene.add_frame("/estimate", show_axes=False)
        scene.add_mesh_simple(
            "/estimate/body",
            body.vertices,
            body.faces,
            color=Colors.ESTIMATE,
            opacity=0.35,
            cast_shadow=False,
        )

        # The target: a ghost carried by a transform gizmo the operator drags.
        self.gizmo = scene.add_transform_controls(
            "/target", scale=0.035, line_width=1.5, depth_test=False, opacity=0.6
        )
        scene.add_mesh_simple(
            "/target/body",
            body.vertices,
            body.faces,
            color=Colors.TARGET,
            opacity=0.4,
            cast_shadow=False,
        )
        scene.add_arrows(
            "/target/heading",
            points=np.array([[[0.0, 0.0, tip], [0.0, 0.0, tip + 0.02]]]),
            colors=np.array([Colors.TARGET], dtype=np.uint8),
            shaft_radius=0.0006,
            head_radius=0.0016,
            head_length=0.004,
        )
        self.gizmo.on_update(self._on_gizmo)

    def _add_forces(self) -> None:
        self.forces = self.server.scene.add_arrows(
            "/forces",
            points=np.zeros((3, 2, 3)),
            colors=np.array(
                [Colors.FORCE_MAGNETIC, Colors.FORCE_WEIGHT, Colors.FORCE_TOTAL], dtype=np.uint8
            ),
            shaft_radius=0.0007,
            head_radius=0.0018,
            head_length=0.004,
        )

    # ---------------------------------------------------------------------------------------
    # Camera
    # ---------------------------------------------------------------------------------------

    def frame_camera(self, client: viser.ClientHandle) -> None:
        """Point a tab's camera at the tank and the arm's wrist."""
        centre = np.asarray(self.params.scene.tank_center_m)
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position = tuple(centre + np.array([0.17, -0.30, 0.07]))
        client.camera.look_at = tuple(centre + np.array([0.02, 0.0, 0.08]))

    # ---------------------------------------------------------------------------------------
    # Target gizmo
    # ---------------------------------------------------------------------------------------

    def on_target_drag(self, callback: TargetDragCallback) -> None:
        """Call ``callback(client, position_m, heading)`` when a drag of the gizmo ends."""
        self._on_target_drag.append(callback)

    def _on_gizmo(self, event: viser.TransformControlsEvent) -> None:
        if event.phase == "start":
            with self._lock:
                self._gizmo_state.dragging = True
        elif event.phase == "end":
            self._drag_ended(event)

    def _drag_ended(self, event: viser.TransformControlsEvent) -> None:
        position = np.array(self.gizmo.position, dtype=float)
        heading = rotation_from_wxyz(np.asarray(self.gizmo.wxyz))[:, 2]
        with self._lock:
            state = self._gizmo_state
            state.dragging = False
            state.commanded = position
            # Hold the gizmo where it was dropped until the reply (release_target) comes.
            state.frozen_until = math.inf
        for callback in self._on_target_drag:
            callback(event.client, position, heading)

    def release_target(self, accepted: bool) -> None:
        """End the wait for a dragged target's reply; a refusal snaps the gizmo back."""
        with self._lock:
            state = self._gizmo_state
            if accepted:
                state.frozen_until = time.monotonic() + TARGET_SETTLE_S
            else:
                state.frozen_until = 0.0
                state.commanded = None

    def _update_gizmo(self, s: proto.State) -> None:
        target = np.asarray(s.target_position)
        with self._lock:
            g = self._gizmo_state
            if g.dragging:
                return
            if g.commanded is not None:
                caught_up = float(np.linalg.norm(target - g.commanded)) < 1e-4
                if not caught_up and time.monotonic() < g.frozen_until:
                    return
                g.commanded = None
        _set_pose(self.gizmo, target, s.target_heading)

    # ---------------------------------------------------------------------------------------
    # State
    # ---------------------------------------------------------------------------------------

    def update(self, s: proto.State) -> None:
        """Apply one state to every scene node.

        Poses are rounded (0.05 mm, 1e-4 rad) before they are assigned: viser skips values
        that did not change, so a capsule hovering still costs the browser no re-render.
        """
        if s.scene != self.shown_scene:
            self.show_scene(s.scene)
        self.arm.update(s)
        _set_pose(self.magnet, s.magnet_position, s.magnet_dipole)
        _set_pose_wxyz(self.capsule, s.capsule_position, s.capsule_orientation)
        _set_pose(self.estimate, s.capsule_position_estimate, s.capsule_heading_estimate)
        self._update_gizmo(s)
        self._update_forces(s)
        self._update_field_lines(s)
        self.drill_target.update(s.drill)

    def _update_forces(self, s: proto.State) -> None:
        self.forces.visible = self.show_forces
        if not self.show_forces:
            return
        origin = np.asarray(s.capsule_position)
        forces = np.array([s.force_magnetic, s.force_weight, s.force_total])
        self.forces.points = np.stack(
            [np.broadcast_to(origin, (3, 3)), origin + FORCE_SCALE_M_PER_N * forces], axis=1
        )

    def _update_field_lines(self, s: proto.State) -> None:
        self.field_lines.visible = self.show_field_lines
        if not self.show_field_lines:
            return
        now = time.monotonic()
        if now - self._last_field_lines < 1.0 / FIELD_LINES_HZ:
            return
        # Re-trace only when the magnet or the capsule moved visibly (0.1 mm, 0.001 rad).
        key = tuple(np.round(np.r_[s.magnet_position, s.capsule_position], 4)) + tuple(
            np.round(s.magnet_dipole, 3)
        )
        if key == self._field_key:
            return
        self._field_key = key
        self._last_field_lines = now
        m_a = self.params.actuator.dipole_moment_a_m2 * np.asarray(s.magnet_dipole)
        points, colors = field_lines.trace_segments(
            s.capsule_position, s.magnet_position, m_a, self.field_lines_settings
        )
        self.field_lines.points = points
        self.field_lines.colors = colors


__all__ = [
    "CAMERA_FOV_DEG",
    "FORCE_SCALE_M_PER_N",
    "Colors",
    "ConsoleScene",
    "hex_color",
    "load_urdf",
    "package_filename_handler",
    "rotation_from_wxyz",
]
