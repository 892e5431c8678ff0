"""From magcap's messages to Foxglove's well-known ones (pure functions, no I/O).

Every Foxglove message is dated by the wall-clock time its source was published [ns since
the epoch], the same as its MCAP log time: Foxglove's panels then agree on one time axis.
The simulation time stays in the JSON channels (``t``).
"""

from __future__ import annotations

import numpy as np
from foxglove.messages import CameraCalibration, CompressedImage, FrameTransforms, Log, LogLevel

from server import protocol as proto
from server.foxglove_io import records
from server.foxglove_io.topics import (
    FRAME_CAMERA,
    FRAME_CAPSULE,
    FRAME_ESTIMATE,
    FRAME_TARGET,
    FRAME_WORLD,
)
from sim.arm.frame_tree import ArmFrames
from sim.camera.optics import FisheyeCamera
from sim.foxglove_messages import (
    IDENTITY_XYZW,
    arm_transforms,
    heading_rotation_xyzw,
    timestamp,
    transform,
    xyzw,
)
from sim.frames import angle_between, rotation_from_wxyz


def state_transforms(state: proto.State, arm: ArmFrames, ns: int) -> FrameTransforms:
    """The arm's tree at the sample's q, and world → capsule (true pose), estimate, target."""
    stamp = timestamp(ns)
    out = arm_transforms(arm, state.q, stamp)
    out.append(
        transform(
            stamp,
            FRAME_WORLD,
            FRAME_CAPSULE,
            state.capsule_position,
            xyzw(state.capsule_orientation),
        )
    )
    out.append(
        transform(
            stamp,
            FRAME_WORLD,
            FRAME_ESTIMATE,
            state.capsule_position_estimate,
            heading_rotation_xyzw(state.capsule_heading_estimate),
        )
    )
    out.append(
        transform(
            stamp,
            FRAME_WORLD,
            FRAME_TARGET,
            state.target_position,
            heading_rotation_xyzw(state.target_heading),
        )
    )
    return FrameTransforms(transforms=out)


def metrics(state: proto.State) -> records.Metrics:
    """The sample's w, threshold, errors and forces, flat for plots."""
    estimate = np.subtract(state.capsule_position_estimate, state.capsule_position)
    return records.Metrics(
        t=state.t,
        seq=state.seq,
        w=state.w,
        w_threshold=state.w_threshold,
        w_hold=state.w_hold,
        tracking_error_m=state.tracking_error_m,
        heading_error_rad=angle_between(
            np.asarray(state.capsule_heading), np.asarray(state.target_heading)
        ),
        estimate_error_m=float(np.linalg.norm(estimate)),
        force_magnetic=state.force_magnetic,
        force_weight=state.force_weight,
        force_total=state.force_total,
        force_total_n=float(np.linalg.norm(state.force_total)),
        gate_violation=state.gate_violation,
        heading_sacrificed=state.heading_sacrificed,
        estop=state.estop,
    )


def event_log(event: proto.Event, ns: int) -> Log:
    """One decision as a log line: accepted at INFO, refused at WARNING."""
    what = event.command.value if event.command is not None else "notice"
    who = event.client or "backend"
    if event.accepted:
        text = f"{what} from {who}: accepted"
        level = LogLevel.Info
    else:
        code = f" [{event.code.value}]" if event.code is not None else ""
        text = f"{what} from {who}: refused{code}"
        level = LogLevel.Warning
    if event.reason:
        text += f": {event.reason}"
    if event.w_now is not None:
        text += f" (w now {event.w_now:.3g}"
        text += f", predicted {event.w_predicted:.3g})" if event.w_predicted is not None else ")"
    return Log(timestamp=timestamp(ns), level=level, message=text, name="magcap/events")


def camera_image(jpeg: bytes, ns: int) -> CompressedImage:
    """One capsule camera frame, in the camera frame (x right, y down, z forward)."""
    return CompressedImage(timestamp=timestamp(ns), frame_id=FRAME_CAMERA, data=jpeg, format="jpeg")


def camera_transform(frame: proto.CameraFrame, ns: int) -> FrameTransforms:
    """Where the frame was rendered from: the lens in the capsule frame (ahead on its z axis,
    the capsule's own axes: the image's u, v and optical axes)."""
    lens = np.asarray(frame.lens_position if frame.lens_position is not None else frame.position)
    rot = rotation_from_wxyz(np.asarray(frame.orientation, dtype=float))
    offset = rot.T @ (lens - np.asarray(frame.position))
    return FrameTransforms(
        transforms=[transform(timestamp(ns), FRAME_CAPSULE, FRAME_CAMERA, offset, IDENTITY_XYZW)]
    )


def camera_calibration(camera: FisheyeCamera, ns: int) -> CameraCalibration:
    """The equidistant fisheye (r = f θ) as Foxglove's Kannala–Brandt model with k1..k4 = 0."""
    f = camera.radius_px / camera.half_fov_rad
    cx, cy = 0.5 * camera.width_px, 0.5 * camera.height_px
    return CameraCalibration(
        timestamp=timestamp(ns),
        frame_id=FRAME_CAMERA,
        width=camera.width_px,
        height=camera.height_px,
        distortion_model="kannala_brandt",
        D=[0.0, 0.0, 0.0, 0.0],
        K=[f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
