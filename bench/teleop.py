"""Figures of rate control (``magcap/cmd/twist``): where the operator waits, and how the fixture
slides.

Latencies: a real backend (real time, its camera child at its default rate, a free loopback
port) and a subscriber session. With the target still, a twist (the first of a drive, 10 mm/s
along ±y, alternating) is sent; ``twist_to_target`` runs to the first state sample at the
subscriber whose target differs, ``twist_to_camera`` to the first camera frame whose pose (its
attachment) lies more than 0.2 mm along the twist from where the camera was when it was sent.
A zero twist then stops the drive and the capsule settles before the next trial.

Sliding (:mod:`sim.teleop_metrics`, in process): commanded at 45° into the stomach's wall and
into the iso-w boundary (the tank, threshold 0.9 × the hover's w), the applied tangential speed
over the commanded tangential component, and the share of the normal component let through.
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import zenoh

from bench.backend import BenchBackend
from bench.timing import percentile
from server import protocol as proto
from server.zenoh_config import client_config

TRIALS = 25
SPEED_M_S = 0.01
SETTLE_S = 1.0
TIMEOUT_S = 3.0
CAMERA_MOVED_M = 2e-4

KEYS = {
    "twist_to_target_ms_p50": "a twist sent to the target moving in state at a subscriber [ms]",
    "twist_to_camera_ms_p50": "a twist sent to the first camera frame rendered from a pose "
    "moved along it (> 0.2 mm) at a subscriber [ms]",
    "twist_trials": "twists measured",
    "fixture_tangential_ratio": "the smaller of the two below (≥ 0.6 wanted)",
    "fixture_tangential_ratio_wall": "45° into the stomach's wall: applied / commanded "
    "tangential speed",
    "fixture_normal_fraction_wall": "the same: share of the commanded normal speed applied",
    "fixture_tangential_ratio_w": "45° into the iso-w boundary (tank, threshold 0.9 × hover w)",
    "fixture_normal_fraction_w": "the same: share of the commanded normal speed applied",
}


class _Watch:
    """The latest target and camera position at a subscriber; when each moved after ``arm``."""

    def __init__(self) -> None:
        self.target: tuple | None = None
        self.camera: np.ndarray | None = None
        self.lock = threading.Lock()
        self.sent: float | None = None
        self.direction = np.zeros(3)
        self._target0: tuple | None = None
        self._camera0: np.ndarray | None = None
        self.target_at: float | None = None
        self.camera_at: float | None = None

    def on_state(self, sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        state = proto.decode_state(sample.payload)
        with self.lock:
            self.target = state.target_position
            if (
                self._target0 is not None
                and self.target_at is None
                and self.target != self._target0
            ):
                self.target_at = now

    def on_camera(self, sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        frame = proto.decode_camera_frame(sample.attachment)
        pos = np.asarray(frame.position)
        with self.lock:
            self.camera = pos
            moved = self._camera0 is not None and (pos - self._camera0) @ self.direction
            if moved and moved > CAMERA_MOVED_M and self.camera_at is None:
                self.camera_at = now

    def arm(self, direction: np.ndarray) -> None:
        with self.lock:
            self.direction = direction
            self._target0, self._camera0 = self.target, self.camera
            self.target_at = self.camera_at = None
            self.sent = time.perf_counter()


def _latencies() -> dict[str, object]:
    with BenchBackend("teleop") as backend:
        return _measure_latencies(backend)


def _measure_latencies(backend: BenchBackend) -> dict[str, object]:
    session = zenoh.open(client_config(backend.port))
    watch = _Watch()
    to_target, to_camera = [], []
    try:
        alive = session.liveliness().declare_token(proto.alive_client_key("bench-teleop"))
        subs = [
            session.declare_subscriber(proto.KEY_STATE, watch.on_state),
            session.declare_subscriber(proto.KEY_CAMERA, watch.on_camera),
        ]
        deadline = time.monotonic() + 90.0
        while watch.camera is None or watch.target is None:
            if time.monotonic() > deadline or not backend.alive():
                raise RuntimeError(
                    f"the backend or its camera did not start; see {backend.log_name}"
                )
            time.sleep(0.05)
        token = _ask(session, "lease", {"client": "bench-teleop", "action": "take"}).token
        time.sleep(3.0)  # the capsule lifts off and settles
        seq = 0
        for i in range(TRIALS):
            direction = np.array([0.0, 1.0 if i % 2 == 0 else -1.0, 0.0])
            seq += 1
            body = {"client": "bench-teleop", "token": token, "seq": seq, "frame": "world",
                    "angular": [0.0, 0.0, 0.0]}  # fmt: skip
            watch.arm(direction)
            _ask(session, "twist", {**body, "linear": list(SPEED_M_S * direction)})
            end = time.monotonic() + TIMEOUT_S
            while time.monotonic() < end and watch.camera_at is None:
                time.sleep(proto.TWIST_REFRESH_S)  # keep driving until the camera has seen it
                seq += 1
                _ask(session, "twist", {**body, "seq": seq, "linear": list(SPEED_M_S * direction)})
            seq += 1
            _ask(session, "twist", {**body, "seq": seq, "linear": [0.0, 0.0, 0.0]})
            if watch.target_at is not None:
                to_target.append((watch.target_at - watch.sent) * 1e3)
            if watch.camera_at is not None:
                to_camera.append((watch.camera_at - watch.sent) * 1e3)
            time.sleep(SETTLE_S)
        del alive, subs
    finally:
        session.close()
    return {
        "twist_to_target_ms_p50": percentile(to_target, 0.5) if to_target else None,
        "twist_to_camera_ms_p50": percentile(to_camera, 0.5) if to_camera else None,
        "twist_trials": len(to_target),
    }


def _ask(session: zenoh.Session, name: str, body: dict) -> proto.Reply:
    replies = list(session.get(proto.cmd_key(name), payload=json.dumps(body).encode(), timeout=5))
    reply = proto.decode_reply(replies[0].ok.payload)
    if not reply.accepted:
        raise RuntimeError(f"{name} refused: {reply.reason}")
    return reply


def _sliding() -> dict[str, object]:
    from sim.teleop_metrics import stomach_wall_run, w_boundary_run

    wall, w = stomach_wall_run(), w_boundary_run()
    return {
        "fixture_tangential_ratio": min(wall.tangential_ratio, w.tangential_ratio),
        "fixture_tangential_ratio_wall": wall.tangential_ratio,
        "fixture_normal_fraction_wall": wall.normal_fraction,
        "fixture_tangential_ratio_w": w.tangential_ratio,
        "fixture_normal_fraction_w": w.normal_fraction,
    }


def run() -> dict[str, object]:
    """Every key of :data:`KEYS` (see the module docstring)."""
    return {**_sliding(), **_latencies()}
