"""An experiment's run as an MCAP file (``python -m sim.experiments NAME --mcap``).

One file per run (``DIR/runs/<variant>.mcap``), one message per control tick on each channel,
dated by simulated time [ns since the run's first tick]; Foxglove's well-known schemas where
they fit, as the backend's recordings (``server.foxglove_io``) use them:

- ``/joint_states`` (``foxglove.JointStates``): the arm's joints [rad];
- ``/tf`` (``foxglove.FrameTransforms``): world → base → each link → flange → magnet; world →
  capsule (true position, heading as the z axis), capsule_estimate, target;
- ``/experiment/metrics`` (JSON, JSON schema ``magcap.ExperimentTick``): t, w, the position and
  heading errors, whether heading was sacrificed;

and the run's metadata (experiment, variant, version, settings).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import re
from pathlib import Path

import foxglove
import msgspec
import numpy as np
from foxglove.channels import FrameTransformsChannel, JointStatesChannel
from foxglove.messages import FrameTransforms

from sim.arm.frame_tree import FRAME_WORLD, ArmFrames
from sim.experiments.log import RunLog, heading_errors_deg
from sim.foxglove_messages import (
    arm_transforms,
    heading_rotation_xyzw,
    joint_states,
    timestamp,
    transform,
)

TOPIC_JOINTS = "/joint_states"
TOPIC_TF = "/tf"
TOPIC_METRICS = "/experiment/metrics"
METADATA_NAME = "magcap.experiment"


class ExperimentTick(msgspec.Struct, frozen=True, kw_only=True):
    """One control tick of an experiment's run (SI units)."""

    t: float
    """Simulated time [s]."""
    w: float
    """Force controllability w."""
    position_error_m: float
    """|capsule − reference| [m]."""
    heading_error_rad: float
    """Angle between the capsule's heading and the reference heading [rad]."""
    heading_sacrificed: bool


def run_file_name(label: str) -> str:
    """A file name for a variant's label ("4 mm/s" → "4-mm-s.mcap")."""
    return (re.sub(r"[^A-Za-z0-9.=_]+", "-", label).strip("-") or "run") + ".mcap"


def write_run_mcap(
    path: Path, log: RunLog, arm, flange_frame: str, metadata: dict[str, object]
) -> Path:
    """Write one run's log to ``path`` (overwritten); the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    ctx = foxglove.Context()
    frames = ArmFrames(arm, flange_frame)
    names = [str(n) for n in arm.model.names[1:]]
    a = log.arrays()
    t0 = float(a["t_s"][0]) if len(a["t_s"]) else 0.0
    err_m = np.linalg.norm(a["p_true_m"] - a["p_ref_m"], axis=1) if len(a["t_s"]) else []
    herr = np.radians(heading_errors_deg(a["h_true"], a["h_ref"])) if len(a["t_s"]) else []
    schema = foxglove.Schema(
        name="magcap.ExperimentTick",
        encoding="jsonschema",
        data=json.dumps(msgspec.json.schema(ExperimentTick)).encode(),
    )
    encode = msgspec.json.Encoder().encode
    with foxglove.open_mcap(path, allow_overwrite=True, context=ctx) as writer:
        writer.write_metadata(METADATA_NAME, {k: _text(v) for k, v in metadata.items()})
        joints_ch = JointStatesChannel(TOPIC_JOINTS, context=ctx)
        tf_ch = FrameTransformsChannel(TOPIC_TF, context=ctx)
        metrics_ch = foxglove.Channel(
            TOPIC_METRICS, schema=schema, message_encoding="json", context=ctx
        )
        estimates = a["h_est"] if len(a["h_est"]) else a["h_true"]
        for k, t in enumerate(a["t_s"]):
            ns = round((float(t) - t0) * 1e9)
            stamp = timestamp(ns)
            joints_ch.log(joint_states(names, a["q_rad"][k], ns), log_time=ns)
            tfs = arm_transforms(frames, a["q_rad"][k], stamp)
            tfs += [
                transform(stamp, FRAME_WORLD, "capsule", a["p_true_m"][k],
                          heading_rotation_xyzw(a["h_true"][k])),
                transform(stamp, FRAME_WORLD, "capsule_estimate", a["p_est_m"][k],
                          heading_rotation_xyzw(estimates[k])),
                transform(stamp, FRAME_WORLD, "target", a["p_ref_m"][k],
                          heading_rotation_xyzw(a["h_ref"][k])),
            ]  # fmt: skip
            tf_ch.log(FrameTransforms(transforms=tfs), log_time=ns)
            tick = ExperimentTick(
                t=float(t),
                w=float(a["w"][k]),
                position_error_m=float(err_m[k]),
                heading_error_rad=float(herr[k]),
                heading_sacrificed=bool(a["sacrificed"][k]),
            )
            metrics_ch.log(encode(tick), log_time=ns)
    return path


def run_metadata(experiment: str, variant: str, settings) -> dict[str, object]:
    """What the file says about its run: experiment, variant, version, settings."""
    try:
        version = importlib.metadata.version("magcap")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    fields = dataclasses.asdict(settings) if dataclasses.is_dataclass(settings) else {}
    return {
        "experiment": experiment,
        "variant": variant,
        "version": version,
        "seed": fields.get("seed"),
        "settings": json.dumps(fields, default=str, sort_keys=True),
    }


def _text(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value, default=str)
