"""From the simulation's :class:`sim.simulation.Snapshot` to the wire's :class:`State`."""

from __future__ import annotations

import math

import numpy as np

from server import protocol as proto
from sim.errors import NonFiniteError
from sim.simulation import Simulation, Snapshot
from sim.teleop import TeleopStep


def build_state(
    sim: Simulation,
    snap: Snapshot,
    *,
    seq: int,
    sim_speed: float,
    lease: str | None,
    exam: proto.ExamStatus | None = None,
    drill: proto.DrillStatus | None = None,
) -> proto.State:
    """The state message of ``snap`` (taken from ``sim`` under the simulation lock).

    Raises:
        NonFiniteError: A number of the snapshot is NaN or infinite (JSON cannot carry it; the
            loop logs it and skips the sample rather than publish nulls).
    """
    cfg = sim.config
    v3 = proto.vec3
    n = sim.arm.n_joints
    tracking = float(np.linalg.norm(snap.capsule_position_m - snap.target_position_m))
    scalars = {
        "t": snap.t_s,
        "estimate_t": snap.estimate_t_s,
        "w": snap.w,
        "w_threshold": snap.w_threshold,
        "tracking_error_m": tracking,
        "preset_progress": snap.preset_progress,
        "age_s": snap.localization_age_s,
        "sim_speed": sim_speed,
    }
    for name, value in scalars.items():
        # An infinite age means "never measured": report it as a large finite number.
        if name == "age_s" and value == math.inf:
            continue
        if not math.isfinite(value):
            raise NonFiniteError(name, value, "a finite number")
    age = snap.localization_age_s if math.isfinite(snap.localization_age_s) else 1e9
    return proto.State(
        seq=seq,
        t=float(snap.t_s),
        sim_speed=float(sim_speed),
        q=proto.joints(snap.q_rad, n),
        joint_names=tuple(sim.arm.joint_names),
        arm=sim.arm.name,
        arm_base=v3(sim.arm.base_m),
        magnet_position=v3(snap.magnet_position_m),
        magnet_dipole=v3(snap.magnet_dipole),
        capsule_position=v3(snap.capsule_position_m),
        capsule_heading=v3(snap.capsule_heading),
        capsule_orientation=proto.quat(snap.capsule_orientation_wxyz),
        capsule_position_estimate=v3(snap.capsule_position_estimate_m),
        capsule_velocity_estimate=v3(snap.capsule_velocity_estimate_m_s),
        capsule_heading_estimate=v3(snap.capsule_heading_estimate),
        target_position=v3(snap.target_position_m),
        target_heading=v3(snap.target_heading),
        tracking_error_m=tracking,
        w=float(snap.w),
        w_threshold=float(snap.w_threshold),
        heading_sacrificed=bool(snap.heading_sacrificed),
        force_magnetic=v3(snap.force_magnetic_n),
        force_weight=v3(snap.force_weight_n),
        force_total=v3(snap.force_total_n),
        preset=snap.preset,
        preset_state=snap.preset_state,
        preset_progress=float(snap.preset_progress),
        exam=exam,
        localization=proto.Localization(
            rate_hz=float(cfg.sensor.rate_hz),
            noise_std_m=float(cfg.sensor.noise_std_m),
            status=snap.localization,
            age_s=float(age),
            heading_sensing=bool(cfg.sensor.heading_sensing),
            heading_noise_std_rad=float(cfg.sensor.heading_noise_std_rad),
        ),
        field_model=cfg.field_model,
        scene=cfg.scene,
        estop=bool(snap.estop),
        lease=lease,
        q_lower=proto.joints(sim.arm.q_lower_rad, n),
        q_upper=proto.joints(sim.arm.q_upper_rad, n),
        weights=proto.joints(sim.controller.joint_weights, n),
        r=float(cfg.controller.r_rad_s),
        heading_damping=float(cfg.controller.heading_damping),
        estimate_t=float(snap.estimate_t_s),
        gate_violation=bool(snap.gate_violation),
        w_hold=_finite_or_none(snap.w_hold),
        w_threshold_min=float(cfg.gate.w_threshold_min),
        w_threshold_max=_finite_or_none(sim.w_threshold_max),
        control_rate_hz=float(cfg.controller.control_rate_hz),
        preset_reason=snap.preset_reason,
        teleop=_teleop(sim.teleop),
        max_linear_speed=float(cfg.teleop.linear_m_s),
        max_angular_speed=float(cfg.teleop.angular_rad_s),
        drill=drill,
    )


def _teleop(step: TeleopStep | None) -> proto.Teleop | None:
    """The wire's view of the latest period of rate control (None: no twist drives)."""
    if step is None:
        return None
    v3 = proto.vec3
    judged = step.decision or step.refusal
    return proto.Teleop(
        active=True,
        commanded_linear=v3(step.commanded_linear_m_s),
        commanded_angular=v3(step.commanded_angular_rad_s),
        applied_linear=v3(step.applied_linear_m_s),
        applied_angular=v3(step.applied_angular_rad_s),
        limited_by=step.limited_by,
        normal=None if step.normal is None else v3(step.normal),
        w_predicted=_finite_or_none(judged.w_predicted) if judged else None,
        w_along=_finite_or_none(judged.w_along) if judged else None,
        w_hold=_finite_or_none(judged.w_hold) if judged else None,
    )


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)
