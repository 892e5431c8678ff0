"""The jfa-map slice (the paper's Figs. 3–4) for the current target heading, in the 3D scene.

A coloured plane through the capsule (the tank centre): at every magnet position on it, the
largest singular value of J̃_FA⁺ with m̂_a from eq. (19) and the arm's IK, on a log colour scale
(dark: well-conditioned; bright: near a singularity; grey: unreachable). The current magnet
position is marked on the plane. The map is computed in a separate process, so the page never
freezes (its IK holds that process's interpreter for seconds), and recomputed when the target
heading turns by more than ``refresh_deg``.
"""

from __future__ import annotations

import functools
import math
import multiprocessing
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import viser

from server import protocol as proto
from sim.params import Params

#: σ range of the colour scale (the paper's maps: 1 to 10³, near-singular above ≈ 70).
SIGMA_RANGE = (1.0, 1000.0)
GREY = (170, 170, 170)
#: Half the side of the square slice around the capsule [m]: the magnet's working region, small
#: enough not to wall off the scene.
HALF_WIDTH_M = 0.3
#: Points are drawn this fraction of the grid spacing, so the scene shows through the gaps.
POINT_FILL = 0.4


class OverlayStatus(StrEnum):
    OFF = "off"
    COMPUTING = "computing"
    SHOWN = "shown"
    FAILED = "failed"


@dataclass(frozen=True)
class SliceData:
    """What the worker sends back: grid points [m], σ per point (NaN = unreachable)."""

    heading: np.ndarray
    arm: str | None
    positions_m: np.ndarray
    sigma: np.ndarray
    spacing_m: float
    near_singular_fraction: float


@functools.cache
def _worker_model(arm_name: str | None):
    """The backend's arm (``State.arm``: one of :mod:`sim.arm.registry`; None: the parameter
    file's), placed as the backend places it."""
    from sim.arm.model import ArmMagnet
    from sim.params import load_params

    params = load_params(arm=arm_name)
    return ArmMagnet(params), params


def compute_slice_data(
    heading: tuple[float, float, float], plane: str, points: int, arm_name: str | None = None
) -> SliceData:
    """In the worker process: one jfa-map slice of ``arm_name``'s arm, flattened for transfer."""
    from sim.analysis.jfa_map import compute_slice

    arm, params = _worker_model(arm_name)
    sl = compute_slice(
        arm, params, np.asarray(heading), plane, points, half_width_m=HALF_WIDTH_M, workers=1
    )
    pos = sl.magnet_positions_m.reshape(-1, 3)
    sigma = sl.sigma.reshape(-1)
    core = np.linalg.norm(pos - np.asarray(params.scene.tank_center_m), axis=1) < 0.1
    keep = ~core
    reach = np.isfinite(sigma[keep])
    near = float(np.mean(sigma[keep][reach] > 70.0)) if reach.any() else 0.0
    spacing = float(abs(sl.u_m[1] - sl.u_m[0]))
    return SliceData(np.asarray(heading), arm_name, pos[keep], sigma[keep], spacing, near)


def sigma_colors(sigma: np.ndarray) -> np.ndarray:
    """RGB (uint8) of σ on a log scale over :data:`SIGMA_RANGE`; grey where NaN."""
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    lo, hi = (math.log10(x) for x in SIGMA_RANGE)
    out = np.empty((sigma.size, 3), dtype=np.uint8)
    ok = np.isfinite(sigma)
    t = np.clip((np.log10(np.where(ok, sigma, 1.0)) - lo) / (hi - lo), 0.0, 1.0)
    out[ok] = (cmap(t[ok])[:, :3] * 255).astype(np.uint8)
    out[~ok] = GREY
    return out


class JfaOverlay:
    """Shows the slice in ``server``'s scene while enabled; see the module docstring."""

    def __init__(
        self,
        server: viser.ViserServer,
        params: Params,
        plane: str = "yz",
        points: int = 41,
        refresh_deg: float = 5.0,
    ) -> None:
        self._server = server
        self._centre = np.asarray(params.scene.tank_center_m, dtype=float)
        self._plane = plane
        self._points = points
        self._refresh_rad = math.radians(refresh_deg)
        self._executor: ProcessPoolExecutor | None = None
        self._future: Future | None = None
        self._pending_heading: np.ndarray | None = None
        self._shown: SliceData | None = None
        self._visible = False
        self.status = OverlayStatus.OFF
        self.detail = ""

    def set_visible(self, visible: bool) -> None:
        self._visible = visible
        if not visible:
            self._server.scene.remove_by_name("/jfa_map")
            self._shown = None
            self.status = OverlayStatus.OFF
            self.detail = ""

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)

    def update(self, s: proto.State) -> None:
        """Called with each applied state (cheap unless a computed slice has arrived)."""
        if not self._visible:
            return
        heading = np.asarray(s.target_heading, dtype=float)
        if self._future is not None:
            if not self._future.done():
                return
            try:
                data = self._future.result()
            except Exception as exc:  # noqa: BLE001 - shown to the operator, not raised
                self.status, self.detail = OverlayStatus.FAILED, f"{type(exc).__name__}: {exc}"
                self._future = None
                return
            self._future = None
            self._draw(data)
        stale = (
            self._shown is None
            or self._shown.arm != s.arm
            or _angle(heading, self._shown.heading) > self._refresh_rad
        )
        if stale and self._future is None:
            self._submit(heading, s.arm)
        self._mark_magnet(np.asarray(s.magnet_position, dtype=float))

    def _submit(self, heading: np.ndarray, arm_name: str | None) -> None:
        if self._executor is None:
            # Spawn, not fork: the console runs threads (Zenoh, viser) that fork would copy.
            self._executor = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        self._future = self._executor.submit(
            compute_slice_data, tuple(heading.tolist()), self._plane, self._points, arm_name
        )
        if self._shown is None:
            self.status, self.detail = OverlayStatus.COMPUTING, "computing the map…"

    def _draw(self, data: SliceData) -> None:
        self._server.scene.add_point_cloud(
            "/jfa_map/plane",
            points=data.positions_m.astype(np.float32),
            colors=sigma_colors(data.sigma),
            point_size=POINT_FILL * data.spacing_m,
            point_shape="square",
        )
        self._shown = data
        h = np.round(data.heading, 2).tolist()
        self.status = OverlayStatus.SHOWN
        self.detail = (
            f"{self._plane} plane for ĥ = {h}: {data.near_singular_fraction * 100:.1f} % of the "
            "reachable plane near-singular (σ > 70)"
        )

    def _mark_magnet(self, magnet_m: np.ndarray) -> None:
        if self._shown is None:
            return
        on_plane = magnet_m.copy()
        axis = 0 if self._plane == "yz" else 1  # the plane holds this coordinate fixed
        on_plane[axis] = self._centre[axis]
        self._server.scene.add_icosphere(
            "/jfa_map/magnet", radius=0.008, color=(230, 30, 30), position=tuple(on_plane)
        )


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))
