"""The arm's joint servo between control updates.

The controller sends joint position commands at the control rate (25 Hz by default, the paper's
arm); between updates the servo moves each joint toward its command in a straight line that
takes one control period, never faster than the joint's speed limit and never past its
position limits. The motion is piecewise linear in time, so positions are computed on demand
rather than integrated step by step (the plant runs at 1 kHz and rarely needs them).
"""

from __future__ import annotations

import numpy as np

from sim.arm.model import ArmMagnet
from sim.errors import OutOfRangeError


class JointServo:
    """Rate-limited joint position servo.

    Attributes:
        control_period_s: Time a commanded move is meant to take [s].
    """

    def __init__(self, arm: ArmMagnet, q0_rad: np.ndarray, control_period_s: float) -> None:
        if not control_period_s > 0:
            raise OutOfRangeError("control_period_s", control_period_s, "a positive period [s]")
        self._lo, self._hi = arm.q_lower_rad, arm.q_upper_rad
        self._qd_max = arm.qd_max_rad_s
        self.control_period_s = control_period_s
        self._q0 = np.clip(arm.check_q(q0_rad), self._lo, self._hi)
        self._q_cmd = self._q0.copy()
        self._v = np.zeros(arm.n_joints)
        # Per joint: time since the segment's start when it arrives [s].
        self._t_end = np.zeros(arm.n_joints)
        self._t = 0.0  # time since the segment started [s]
        self._duration = 0.0

    @property
    def q_rad(self) -> np.ndarray:
        """Current joint angles [rad]."""
        if self._t >= self._duration:
            return self._q_cmd.copy()
        return self._q0 + self._v * np.minimum(self._t, self._t_end)

    def q_after(self, dt_s: float) -> np.ndarray:
        """Joint angles ``dt_s`` seconds from now if no new command arrives [rad]."""
        t = self._t + dt_s
        if t >= self._duration:
            return self._q_cmd.copy()
        return self._q0 + self._v * np.minimum(t, self._t_end)

    @property
    def qd_rad_s(self) -> np.ndarray:
        """Current joint velocities [rad/s]."""
        return np.where(self._t < self._t_end, self._v, 0.0)

    @property
    def q_command_rad(self) -> np.ndarray:
        return self._q_cmd.copy()

    @property
    def moving(self) -> bool:
        return self._t < self._duration

    def command(self, q_cmd_rad: np.ndarray) -> None:
        """Accept a new joint position command; the motion toward it takes one control period."""
        q_now = self.q_rad
        q_cmd = np.clip(np.asarray(q_cmd_rad, dtype=float), self._lo, self._hi)
        delta = q_cmd - q_now
        v = np.clip(delta / self.control_period_s, -self._qd_max, self._qd_max)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_end = np.where(v != 0.0, delta / v, 0.0)
        self._q0, self._q_cmd, self._v, self._t_end = q_now, q_cmd, v, t_end
        self._t = 0.0
        self._duration = float(t_end.max())

    def hold(self) -> None:
        """Stop where the arm is (e-stop, localization loss)."""
        q = self.q_rad
        self._q0, self._q_cmd = q, q.copy()
        self._v = np.zeros(q.size)
        self._t_end = np.zeros(q.size)
        self._t = self._duration = 0.0

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds pass."""
        self._t += dt_s
