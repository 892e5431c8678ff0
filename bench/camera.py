"""Figures of the capsule camera, and what it costs the control loop.

- ``camera_render_ms_p50`` (p90 too): one 160 × 160 frame of the shipped stomach plus the
  coverage update (:func:`sim.camera.visibility.visible_faces` and :meth:`Coverage.add`) [ms],
  in this process, over poses of a tour around the phantom's home point; target ≤ 15 ms.
  ``camera_frame_ms_p50`` and ``camera_visible_ms_p50`` are its two parts, ``camera_jpeg_ms_p50``
  the encoding the camera node adds.
- ``camera_hz``: distinct frames per second at a subscriber of ``magcap/camera`` (the backend
  with its camera process, real time); target ≥ 10.
- The control loop with the camera off and on, in the same run (two backends one after the
  other, real time, each measured over :data:`WINDOW_S`): ``state_hz_camera_off`` /
  ``state_hz_camera_on`` at a subscriber, and from the backend's own loop statistics (its
  closing log line) ``tick_ms_p50_camera_*``, ``tick_ms_p99_camera_*``, ``max_drift_ms_camera_*``.
- ``camera_load_avg_1min``: the machine's load when the group started (wall-clock figures on a
  shared two-core machine depend on it).
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from bench.timing import free_port, percentile
from server import protocol as proto
from server.zenoh_config import client_config

ROOT = Path(__file__).resolve().parents[1]
FRAMES = 120
WARM_UP_S = 4.0
WINDOW_S = 8.0
KEYS = {
    "camera_load_avg_1min": "the machine's load when the camera group started",
    "camera_render_ms_p50": "one 160 × 160 stomach frame + the coverage update, in process [ms]"
    " (target ≤ 15)",
    "camera_render_ms_p90": "the same, 90th percentile [ms]",
    "camera_frame_ms_p50": "its frame: Embree rays and the compiled shading [ms]",
    "camera_visible_ms_p50": "its coverage update: visible faces and Coverage.add [ms]",
    "camera_jpeg_ms_p50": "the JPEG the camera node adds [ms]",
    "state_hz_camera_off": "state samples per second at a subscriber, camera off",
    "tick_ms_p50_camera_off": "the loop's step (its closing log line), median, camera off [ms]",
    "tick_ms_p99_camera_off": "the same, 99th percentile [ms]",
    "max_drift_ms_camera_off": "largest |published t − paced clock|, camera off [ms]",
    "state_hz_camera_on": "state samples per second, camera on (same run)",
    "tick_ms_p50_camera_on": "the loop's step, median, camera on [ms]",
    "tick_ms_p99_camera_on": "the same, 99th percentile [ms]",
    "max_drift_ms_camera_on": "largest drift, camera on [ms]",
    "camera_hz": "distinct camera frames per second at a subscriber (target ≥ 10)",
}
_LOOP_LINE = re.compile(
    r"loop stopped: .*?(?:tick|step) (?P<p50>[\d.]+) ms p50 / (?P<p99>[\d.]+) ms p99, "
    r"max drift (?P<drift>[\d.]+) ms"
)


def render_figures() -> dict[str, float]:
    """The in-process frame and coverage costs (module docstring)."""
    from sim.anatomy import default_stomach
    from sim.camera import CapsuleCameraRenderer, Coverage, camera_pose, encode_jpeg, visible_faces
    from sim.camera.scene import MucosaScene
    from sim.camera.scenes import stomach_mesh
    from sim.frames import quaternion_z_to

    stomach = default_stomach()
    geometry = stomach_mesh(stomach)
    scene = MucosaScene(geometry.mesh, geometry.face_landmarks, geometry.landmarks)
    renderer = CapsuleCameraRenderer(scene)
    coverage = Coverage(scene)
    rng = np.random.default_rng(0)
    poses = []
    for _ in range(FRAMES):
        heading = rng.normal(size=3)
        q = quaternion_z_to(heading / np.linalg.norm(heading))
        poses.append(camera_pose(stomach.home_m + rng.uniform(-0.015, 0.015, 3), q, 0.012))
    renderer.render(poses[0])  # compiled kernels loaded
    frame_ms, visible_ms, jpeg_ms = [], [], []
    for pose in poses:
        t0 = time.perf_counter()
        frame = renderer.render(pose)
        t1 = time.perf_counter()
        coverage.add(visible_faces(scene, pose))
        t2 = time.perf_counter()
        encode_jpeg(frame.image)
        t3 = time.perf_counter()
        frame_ms.append((t1 - t0) * 1e3)
        visible_ms.append((t2 - t1) * 1e3)
        jpeg_ms.append((t3 - t2) * 1e3)
    total = [a + b for a, b in zip(frame_ms, visible_ms, strict=True)]
    return {
        "camera_render_ms_p50": statistics.median(total),
        "camera_render_ms_p90": percentile(total, 0.9),
        "camera_frame_ms_p50": statistics.median(frame_ms),
        "camera_visible_ms_p50": statistics.median(visible_ms),
        "camera_jpeg_ms_p50": statistics.median(jpeg_ms),
    }


def _live(camera: bool) -> dict[str, float]:
    """One real-time backend (with or without its camera) measured from a subscriber."""
    port = free_port()
    log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - the backend writes it until the end
        prefix="bench-camera-", suffix=".log", delete=False
    )
    args = [sys.executable, "-m", "server", "--port", str(port), "--log-level", "INFO"]
    args += ["--camera-scene", "stomach"] if camera else ["--no-camera"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    backend = subprocess.Popen(args, cwd=ROOT, stdout=log, stderr=log, env=env)
    session = zenoh.open(client_config(port))
    states, frames = [0], [0]
    session.declare_subscriber(proto.KEY_STATE, lambda _s: states.__setitem__(0, states[0] + 1))
    session.declare_subscriber(proto.KEY_CAMERA, lambda _s: frames.__setitem__(0, frames[0] + 1))
    try:
        deadline = time.monotonic() + 90.0
        while states[0] == 0 or (camera and frames[0] == 0):
            if time.monotonic() > deadline or backend.poll() is not None:
                raise RuntimeError(f"the backend did not start; see {log.name}")
            time.sleep(0.05)
        time.sleep(WARM_UP_S)
        s0, f0, t0 = states[0], frames[0], time.monotonic()
        time.sleep(WINDOW_S)
        s1, f1, t1 = states[0], frames[0], time.monotonic()
    finally:
        session.close()
        backend.terminate()
        backend.wait(15)
        log.close()
    text = Path(log.name).read_text(errors="replace")
    os.unlink(log.name)
    match = _LOOP_LINE.search(text)
    suffix = "on" if camera else "off"
    out = {
        f"state_hz_camera_{suffix}": (s1 - s0) / (t1 - t0),
        f"tick_ms_p50_camera_{suffix}": float(match["p50"]) if match else float("nan"),
        f"tick_ms_p99_camera_{suffix}": float(match["p99"]) if match else float("nan"),
        f"max_drift_ms_camera_{suffix}": float(match["drift"]) if match else float("nan"),
    }
    if camera:
        out["camera_hz"] = (f1 - f0) / (t1 - t0)
    return out


def run() -> dict[str, float]:
    figures = {"camera_load_avg_1min": os.getloadavg()[0]}  # the machine is shared: context
    figures.update(render_figures())
    figures.update(_live(camera=False))
    figures.update(_live(camera=True))
    return figures


if __name__ == "__main__":
    import json

    print(json.dumps(run()))
