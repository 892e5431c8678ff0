"""Driving by camera: the capsule camera as the large view, with what the operator steers by.

In the camera layout (:class:`Layout`) the tab's page shows, where the 3D view was:

- the latest ``magcap/camera`` frame, scaled up (:func:`image_html`; HTML, the JPEG as the
  camera node encoded it);
- over it (:func:`overlay_html`, an SVG on the same square): a mark at the image centre (the
  capsule's heading now), the crosshair of the target heading projected through the lens
  (equidistant fisheye, :mod:`sim.camera.optics`), the commanded (dashed) and applied (solid)
  linear velocity of ``State.teleop`` projected onto the image plane, and w, the gate's zone,
  what limited the motion and the heading flag.

The 3D view is hidden, not covered: viser draws its canvas only while it is on screen (it
renders on demand and not at all out of view), and every software-rendered frame delays the
browser's input events (docs/operator.md, the bench's ``mouse_click_to_target_ms_p50``). The
3D view is one click away (the layout button). viser's scene background image was the other
way to show the camera; it goes through the same software-rendered canvas, which is the cost
this layout removes.

The page's geometry is restyled by a ``<style>`` in a panel HTML element (:func:`layout_css`):
viser offers no layout API beyond docking the panel.
"""

from __future__ import annotations

import base64
import html
import math
from enum import StrEnum

import numpy as np

from app.gate_zone import ZONE_COLORS, gate_zone
from server import protocol as proto
from sim.frames import rotation_from_wxyz

VIEW_ID = "magcap-drive-view"
"""DOM id of the large camera view (the browser tests and the bench find it by it)."""
OVERLAY_ID = "magcap-drive-overlay"
"""DOM id of the SVG drawn over it."""
CROSSHAIR_ID = "magcap-crosshair"
"""DOM id of the target heading's crosshair."""
ARROW_SCALE = 0.4
"""An arrow at the speed limit is this fraction of the image's width long."""


class Layout(StrEnum):
    """What a tab shows beside its panel."""

    SCENE = "3d"
    """The 3D view of arm, magnet, capsule and scene."""
    CAMERA = "camera"
    """The capsule camera, large, to drive by."""


def layout_css(layout: Layout, pad_ids: list[str]) -> str:
    """The ``<style>`` of a layout. ``pad_ids``: DOM ids of the drive pad's buttons, set two
    per row so that the pad fits under the e-stop at 1280 × 720."""
    pairs = ",".join(f'div:has(> button[id="{i}"])' for i in pad_ids)
    pad = (
        f"{pairs}{{display:inline-block;vertical-align:top;"
        "width:calc(50% - 2 * var(--mantine-spacing-xs));box-sizing:border-box}"
        if pad_ids
        else ""
    )
    if layout is Layout.SCENE:
        return f"<style>{pad}</style>"
    # The viewer's box keeps its place in the layout (its child is hidden), so the view can
    # take its rectangle: the page's script (app.hotkeys) copies it into these variables.
    box = (
        "position:fixed;left:var(--magcap-view-left,0px);top:var(--magcap-view-top,0px);"
        "width:var(--magcap-view-width,calc(100vw - 388px));"
        "height:var(--magcap-view-height,100vh);"
    )
    return (
        "<style>"
        f"{pad}"
        # The 3D canvas's viewer element (the one viser watches to know it is on screen).
        "div:has(> div > div > canvas[data-engine]){display:none!important}"
        f"#{VIEW_ID},#{OVERLAY_ID}{{{box}display:flex;align-items:center;"
        "justify-content:center;pointer-events:none}"
        f"#{VIEW_ID}{{z-index:4;background:#0b0b0b}}#{OVERLAY_ID}{{z-index:5}}"
        ".magcap-square{position:relative;height:min(100%,100vw);aspect-ratio:1;max-width:100%}"
        "</style>"
    )


def image_html(jpeg: bytes | None, frame: proto.CameraFrame | None) -> str:
    """The large view: the JPEG (or a placeholder) filling a centred square."""
    if jpeg is None or frame is None:
        inner = (
            '<div style="color:#999;display:flex;height:100%;align-items:center;'
            'justify-content:center">no camera</div>'
        )
        seq = -1
    else:
        src = "data:image/jpeg;base64," + base64.b64encode(jpeg).decode("ascii")
        inner = (
            f'<img src="{src}" alt="capsule camera" '
            'style="width:100%;height:100%;display:block;border-radius:50%"/>'
        )
        seq = frame.seq
    return f'<div id="{VIEW_ID}" data-seq="{seq}"><div class="magcap-square">{inner}</div></div>'


def project(direction: np.ndarray, orientation: proto.Quat, fov_deg: float) -> tuple[float, float]:
    """Where a world direction lands in the image, as (u, v) in [0, 1] of its width and height
    (the centre is (0.5, 0.5)); directions outside the field of view land on the rim."""
    body = rotation_from_wxyz(np.asarray(orientation, dtype=float)).T @ np.asarray(direction)
    theta = math.atan2(math.hypot(body[0], body[1]), body[2])
    r = min(theta / math.radians(fov_deg / 2.0), 1.0)
    phi = math.atan2(body[1], body[0])
    return 0.5 + 0.5 * r * math.cos(phi), 0.5 + 0.5 * r * math.sin(phi)


def _image_plane(v: np.ndarray, orientation: proto.Quat) -> np.ndarray:
    """A world vector's components along the image's u and v axes (body x and y)."""
    return (rotation_from_wxyz(np.asarray(orientation, dtype=float)).T @ v)[:2]


def _arrow(vec: np.ndarray, limit: float, color: str, dash: str, name: str) -> str:
    n = float(np.linalg.norm(vec))
    if n < 1e-9 or limit <= 0:
        return ""
    end = 50.0 + 100.0 * ARROW_SCALE * vec / limit
    return (
        f'<line class="magcap-{name}" x1="50" y1="50" x2="{end[0]:.2f}" y2="{end[1]:.2f}" '
        f'stroke="{color}" stroke-width="0.9" stroke-dasharray="{dash}" '
        'marker-end="url(#magcap-head)"/>'
    )


def overlay_html(state: proto.State | None, fov_deg: float | None) -> str:
    """The SVG over the view: centre mark, target crosshair, motion arrows and the gate."""
    if state is None or fov_deg is None:
        return f'<div id="{OVERLAY_ID}"></div>'
    q = state.capsule_orientation
    parts = ['<circle cx="50" cy="50" r="1.2" fill="none" stroke="#fff" stroke-width="0.4"/>']
    if q is not None:
        u, v = project(np.asarray(state.target_heading), q, fov_deg)
        x, y = 100.0 * u, 100.0 * v
        parts.append(
            f'<g id="{CROSSHAIR_ID}" data-u="{u:.4f}" data-v="{v:.4f}" stroke="#51cf66" '
            'stroke-width="0.6">'
            f'<line x1="{x - 5:.2f}" y1="{y:.2f}" x2="{x - 1.5:.2f}" y2="{y:.2f}"/>'
            f'<line x1="{x + 1.5:.2f}" y1="{y:.2f}" x2="{x + 5:.2f}" y2="{y:.2f}"/>'
            f'<line x1="{x:.2f}" y1="{y - 5:.2f}" x2="{x:.2f}" y2="{y - 1.5:.2f}"/>'
            f'<line x1="{x:.2f}" y1="{y + 1.5:.2f}" x2="{x:.2f}" y2="{y + 5:.2f}"/></g>'
        )
    teleop = state.teleop
    limited = None
    if teleop is not None and teleop.active and q is not None:
        limit = state.max_linear_speed or 0.0
        cmd = _image_plane(np.asarray(teleop.commanded_linear), q)
        app_ = _image_plane(np.asarray(teleop.applied_linear), q)
        parts.append(_arrow(cmd, limit, "#ffffff", "2 1.2", "commanded"))
        color = "#ffa94d" if teleop.limited_by else "#51cf66"
        parts.append(_arrow(app_, limit, color, "", "applied"))
        limited = teleop.limited_by
    zone = gate_zone(state.w, state.w_threshold)
    lines = [
        f"w <b>{state.w:.3g}</b> · threshold {state.w_threshold:.3g} · "
        f'<span style="color:{ZONE_COLORS[zone]}">{zone.value}</span>'
    ]
    if limited is not None:
        lines.append(f'<span style="color:#ffa94d">limited by {html.escape(limited.value)}</span>')
    if state.gate_violation:
        lines.append('<span style="color:#ff6b6b">gate violation: target frozen</span>')
    if state.heading_sacrificed:
        lines.append('<span style="color:#ff6b6b">heading sacrificed</span>')
    text = "<br>".join(lines)
    svg = (
        '<svg viewBox="0 0 100 100" style="position:absolute;inset:0;width:100%;height:100%">'
        '<defs><marker id="magcap-head" viewBox="0 0 6 6" refX="5" refY="3" markerWidth="4" '
        'markerHeight="4" orient="auto"><path d="M0,0 L6,3 L0,6 z" fill="context-stroke"/>'
        f"</marker></defs>{''.join(parts)}</svg>"
    )
    label = (
        '<div id="magcap-drive-gate" style="position:absolute;top:8px;left:10px;'
        "font:600 14px monospace;line-height:1.5;color:#fff;text-shadow:0 0 3px #000;"
        f'background:#0008;padding:2px 8px;border-radius:6px">{text}</div>'
    )
    return (
        f'<div id="{OVERLAY_ID}" data-limited="{limited.value if limited else ""}">'
        f'<div class="magcap-square">{svg}</div>{label}</div>'
    )


__all__ = [
    "CROSSHAIR_ID",
    "OVERLAY_ID",
    "VIEW_ID",
    "Layout",
    "image_html",
    "layout_css",
    "overlay_html",
    "project",
]
