"""The capsule camera in the console: the live view, the exam checklist, and the 3D tint.

- :class:`CameraPanel` (one per tab): the latest ``magcap/camera`` frame, large, with the
  heading-sacrificed flag and w drawn over it (HTML over the JPEG: the frame is shown as the
  camera node encoded it, no decoding or re-encoding here), then the six-landmark checklist
  (a tick at ≥ 90 % of a landmark's area), the total coverage and the exam timer.
- :class:`CoverageTint` (the shared 3D scene): the faces seen so far, drawn over the mucosa in a
  tint, rebuilt at most :data:`TINT_HZ` times a second and only when the seen set changed.
"""

from __future__ import annotations

import base64
import html
import math
import time

import numpy as np
import viser

from app.gate_zone import GateZone, gate_zone
from server import protocol as proto
from sim.camera.scenes import SceneMesh, scene_mesh
from sim.errors import MagcapError
from sim.params import Params
from sim.scene import Scene

TINT_HZ = 1.0
"""The seen-face tint is rebuilt at most this often [Hz] (the browser renders in software)."""
TINT_RGB = (60, 200, 120)
"""Colour of the seen faces in the 3D view."""
TINT_INSET_M = 4e-4
"""The tint is drawn this far inside the wall [m], so that it never fights with the wall."""
LANDMARK_ORDER = ("cardia", "fundus", "body", "angulus", "antrum", "pylorus")
"""The checklist's order (the exam's)."""
NO_FRAME_HTML = (
    '<div id="magcap-camera" data-seq="-1" style="aspect-ratio:1;background:#111;color:#999;'
    'display:flex;align-items:center;justify-content:center;border-radius:6px">no camera</div>'
)


def exam_clock(seconds: float) -> str:
    """``m:ss`` of an exam's elapsed time."""
    s = max(0, int(seconds))
    return f"{s // 60}:{s % 60:02d}"


def camera_html(jpeg: bytes, frame: proto.CameraFrame) -> str:
    """The view: the JPEG as a data URI, w and the heading flag over it."""
    src = "data:image/jpeg;base64," + base64.b64encode(jpeg).decode("ascii")
    w = "" if frame.w is None else f"w {frame.w:.3g}"
    low = (
        frame.w is not None
        and frame.w_threshold is not None
        and gate_zone(frame.w, frame.w_threshold) is not GateZone.COMFORTABLE
    )
    flag = (
        '<div id="magcap-camera-flag" style="position:absolute;bottom:6px;left:0;right:0;'
        "text-align:center;font:700 13px sans-serif;color:#fff;"
        'text-shadow:0 0 3px #000"><span style="background:#e03131cc;padding:2px 8px;'
        'border-radius:8px">HEADING SACRIFICED</span></div>'
        if frame.heading_sacrificed
        else ""
    )
    return (
        f'<div style="position:relative;line-height:0">'
        f'<img id="magcap-camera" data-seq="{frame.seq}" data-t="{frame.t:.3f}" src="{src}" '
        f'style="width:100%;border-radius:6px;background:#000" alt="capsule camera"/>'
        f'<div style="position:absolute;top:6px;left:8px;font:600 13px monospace;line-height:1.2;'
        f'color:{"#ffa8a8" if low else "#fff"};text-shadow:0 0 3px #000">{html.escape(w)}</div>'
        f'<div style="position:absolute;top:6px;right:8px;font:12px monospace;line-height:1.2;'
        f'color:#ddd;text-shadow:0 0 3px #000">{frame.fov_deg:.0f}°</div>'
        f"{flag}</div>"
    )


def checklist_html(report: proto.CoverageReport | None) -> str:
    """The six landmarks (fraction seen, tick when complete), total and the exam timer."""
    if report is None:
        return '<div id="magcap-checklist" data-total="0">coverage: waiting for the camera</div>'
    names = [n for n in LANDMARK_ORDER if n in report.landmarks]
    names += sorted(set(report.landmarks) - set(names))
    rows = []
    for name in names:
        fraction = report.landmarks[name]
        done = report.complete.get(name, False)
        mark = "✔" if done else "○"
        color = "#2f9e44" if done else "#868e96"
        rows.append(
            f'<div class="magcap-landmark" data-landmark="{html.escape(name)}" '
            f'data-fraction="{fraction:.4f}" data-complete="{str(done).lower()}" '
            f'style="display:flex;gap:6px;align-items:center">'
            f'<span style="color:{color};width:1em">{mark}</span>'
            f'<span style="width:5.5em">{html.escape(name)}</span>'
            f'<span style="flex:1;height:7px;background:#e9ecef;border-radius:4px">'
            f'<span style="display:block;height:7px;width:{100 * fraction:.1f}%;'
            f'background:{color};border-radius:4px"></span></span>'
            f'<span style="width:3em;text-align:right">{100 * fraction:.0f} %</span></div>'
        )
    elapsed = exam_clock(report.t - report.exam_started_t)
    done = sum(report.complete.get(n, False) for n in names)
    head = (
        f'<div style="display:flex;justify-content:space-between;font-weight:600">'
        f"<span>mucosa seen {100 * report.total:.1f} %</span>"
        f'<span id="magcap-exam-timer">exam {elapsed}</span></div>'
    )
    summary = f"<div>landmarks {done}/{len(names)}</div>" if names else ""
    return (
        f'<div id="magcap-checklist" data-total="{report.total:.4f}" '
        f'style="font-size:12px;line-height:1.6">{head}{summary}{"".join(rows)}</div>'
    )


class CameraPanel:
    """The camera view and the checklist in one tab's panel (built where it is called)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.view = gui.add_html(NO_FRAME_HTML)
        self.checklist = gui.add_html(checklist_html(None))
        self._frame_seq: int | None = None
        self._report: proto.CoverageReport | None = None

    def update(
        self,
        camera: tuple[bytes, proto.CameraFrame] | None,
        coverage: proto.CoverageReport | None,
    ) -> None:
        """Show the latest frame and report (each only when it changed)."""
        # Hidden in the camera layout (the large view shows the frame): nothing to send.
        if camera is not None and self.view.visible and camera[1].seq != self._frame_seq:
            self._frame_seq = camera[1].seq
            self.view.content = camera_html(*camera)
        if coverage is not None and coverage is not self._report:
            self._report = coverage
            self.checklist.content = checklist_html(coverage)


class CoverageTint:
    """The seen faces over the mucosa in the shared 3D scene (module docstring)."""

    def __init__(self, server: viser.ViserServer, params: Params) -> None:
        self.server = server
        self.params = params
        self._geometry: dict[Scene, SceneMesh | None] = {}
        self._handle: viser.SceneNodeHandle | None = None
        self._last_key: tuple[str, int, str] | None = None
        self._last_build = -math.inf
        self.seen_faces = 0
        """Faces tinted now."""

    def _mesh(self, scene: Scene | None) -> SceneMesh | None:
        if scene is None:
            return None
        if scene not in self._geometry:
            try:
                self._geometry[scene] = scene_mesh(scene, self.params)
            except MagcapError:
                self._geometry[scene] = None
        return self._geometry[scene]

    def update(self, report: proto.CoverageReport | None) -> None:
        """Re-tint from ``report`` when the seen set changed (at most :data:`TINT_HZ`)."""
        now = time.monotonic()
        if report is None or now - self._last_build < 1.0 / TINT_HZ:
            return
        key = (report.scene, report.faces, report.seen)
        if key == self._last_key:
            return
        geometry = self._mesh(report.scene)
        if geometry is None or len(geometry.mesh.faces) != report.faces:
            return
        try:
            seen = proto.unpack_face_mask(report.seen, report.faces)
        except proto.ProtocolError:
            return
        self._last_key, self._last_build = key, now
        self._draw(geometry, np.flatnonzero(seen))

    def _draw(self, geometry: SceneMesh, faces: np.ndarray) -> None:
        if self._handle is not None:
            self._handle.remove()
            self._handle = None
        self.seen_faces = len(faces)
        if len(faces) == 0:
            return
        mesh = geometry.mesh
        tri = np.asarray(mesh.faces)[faces]
        used, inverse = np.unique(tri, return_inverse=True)
        # Inward (the mucosa is seen from inside): against the outward vertex normals.
        vertices = mesh.vertices[used] - TINT_INSET_M * mesh.vertex_normals[used]
        self._handle = self.server.scene.add_mesh_simple(
            "/coverage/seen",
            vertices.astype(np.float32),
            inverse.reshape(-1, 3).astype(np.uint32),
            color=TINT_RGB,
            opacity=0.55,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
