"""Rate control of the target (a twist), with the gate as a forbidden-region virtual fixture.

An operator on a joystick commands velocities, not steps: a linear velocity of the target
[m/s] and an angular velocity of its heading [rad/s]. Every control period the twist becomes
an increment of the target (velocity × period), and that increment is judged by the gate like
every other motion. Where the whole increment would be refused, the fixture (Rosenberg 1993;
Abbott, Marayong & Okamura 2007) applies the largest part that is not: the increment projected
onto the tangent of the boundary it would cross, nothing along the boundary's normal, so the
operator slides along the limit instead of stopping at it.

**The increment space.** Position [m] and heading [rad] are made commensurable by the speed
limits: an increment ``(dp, dθ)`` is the 5-vector ``s = (dp / (v_max T), a / (ω_max T))``,
with ``a`` the heading rotation in the two directions normal to the heading (roll has no
effect) and T the control period. A command at the speed limits has ``|s| <= √2``.

**The boundaries.**

- The workspace (the tank's box, the stomach's lumen with room for the capsule): a new target
  beyond it is projected back onto it (:meth:`sim.workspace.TankWorkspace.project_target`: the
  box's clamp; the distance field's gradient in the stomach), which removes only the part of
  the increment that crosses the wall, along the wall's normal.
- The gate (w): its normal is the gradient of the predicted w of the holding configuration
  (:attr:`sim.gate.GateDecision.w_predicted`; the iso-w surface is of the targets' w) at the
  current target, by forward differences of the same prediction that judges (one per
  coordinate, only when the whole increment was refused), **within the parts the operator
  commanded**: the position part when the twist moves the target, the heading part when it
  turns the heading, both when it does both. The increment loses its component along that
  gradient when that component lowers w. (The whole 5-D gradient is dominated by the heading
  near the hover: projecting a pure translation on its tangent kept most of the motion into
  the boundary, ≈ 35 % of the normal part, and bought it with a heading turn nobody asked
  for; straight into the boundary the target went on creeping while the camera turned. The
  fixture adds no motion of a kind the operator did not command.)
  The boundary is curved, so the tangential part alone may still be refused: it is then tried
  with a little of the gradient added (it raises w, which the rule lets pass), then shortened.

Every applied increment is one the gate accepted: the fixture only chooses what to ask.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sim.errors import OutOfRangeError
from sim.frames import capsule_frame, rotation_from_vector
from sim.gate import GateCode, GateDecision, JogFrame
from sim.workspace import StomachWorkspace, TankWorkspace


class LimitedBy(StrEnum):
    """What kept the applied twist from the commanded one."""

    GATE = "gate"
    """The predicted w: the increment was projected onto the iso-w boundary (or held)."""
    WORKSPACE = "workspace"
    """The tank's walls or the stomach's lumen, or the magnet's clearance from the body."""
    SPEED = "speed"
    """The speed limits (``max_linear_speed``, ``max_angular_speed``) clipped the command."""


LINEAR_SPEED_RANGE_M_S = (0.0005, 0.05)
"""The range a client may set ``max_linear_speed`` in [m/s] (0.5–50 mm/s)."""
ANGULAR_SPEED_RANGE_RAD_S = (math.radians(1.0), math.radians(90.0))
"""The range a client may set ``max_angular_speed`` in [rad/s] (1–90 °/s)."""


@dataclass(frozen=True)
class SpeedLimits:
    """The largest speeds a twist may command (larger ones are scaled down to them).

    Attributes:
        linear_m_s: Of the target's position [m/s] (default 10 mm/s: the exam's pace).
        angular_rad_s: Of the target's heading [rad/s] (default 30 °/s).
    """

    linear_m_s: float = 0.01
    angular_rad_s: float = math.radians(30.0)

    def __post_init__(self) -> None:
        for name, value, (lo, hi) in (
            ("max_linear_speed", self.linear_m_s, LINEAR_SPEED_RANGE_M_S),
            ("max_angular_speed", self.angular_rad_s, ANGULAR_SPEED_RANGE_RAD_S),
        ):
            if not (isinstance(value, int | float) and lo <= value <= hi):
                raise OutOfRangeError(name, value, f"[{lo:g}, {hi:g}]")


def driver_axes(heading: np.ndarray) -> np.ndarray:
    """3×3 matrix whose columns are the driver's axes in world coordinates: forward (the
    heading), right and up, as seen from the capsule's camera with a level horizon.

    Built on :func:`sim.frames.capsule_frame` (its x is horizontal): forward = z_c,
    right = −x_c, up = y_c. (Forward, right, up is a left-handed triple: angular rates are
    therefore given as pitch and yaw, see :func:`twist_to_world`.)
    """
    c = capsule_frame(heading)
    return np.column_stack([c[:, 2], -c[:, 0], c[:, 1]])


def twist_to_world(
    frame: JogFrame, linear: np.ndarray, angular: np.ndarray, heading: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The twist in the world frame: (linear [m/s], angular [rad/s] as a rotation-vector rate),
    the angular part's component along the heading (roll, which moves nothing) removed.

    ``frame`` world: both given in world axes. ``frame`` capsule: linear as (forward, right,
    up) components, angular as (roll, pitch, yaw) rates: pitch > 0 tips the heading up, yaw > 0
    turns it right (roll is ignored).
    """
    h = np.asarray(heading, dtype=float)
    linear, angular = np.asarray(linear, dtype=float), np.asarray(angular, dtype=float)
    if frame is JogFrame.CAPSULE:
        axes = driver_axes(h)
        v = axes @ linear
        omega = angular[1] * axes[:, 1] - angular[2] * axes[:, 2]
    else:
        v, omega = linear.copy(), angular.copy()
    return v, omega - float(omega @ h) * h


@dataclass(frozen=True)
class TeleopStep:
    """One control period of rate control: what was commanded, what was applied, and why they
    differ. Velocities in the world frame (angular: rotation-vector rate of the heading).

    Attributes:
        commanded_linear_m_s, commanded_angular_rad_s: The operator's twist (before limits).
        applied_linear_m_s, applied_angular_rad_s: The increment applied, over the period.
        limited_by: What made them differ (None: applied as commanded).
        normal: The boundary's unit normal in world position space, pointing into the
            forbidden side (toward the wall, or toward lower w); None when no boundary limited
            the twist or the boundary has no position part (a pure heading limit).
        decision: The gate's acceptance of the applied increment (None: nothing applied).
        refusal: The gate's refusal of the whole increment, when there was one.
    """

    commanded_linear_m_s: np.ndarray
    commanded_angular_rad_s: np.ndarray
    applied_linear_m_s: np.ndarray
    applied_angular_rad_s: np.ndarray
    limited_by: LimitedBy | None
    normal: np.ndarray | None
    decision: GateDecision | None
    refusal: GateDecision | None = None

    @property
    def moved(self) -> bool:
        return self.decision is not None


#: Gate codes the w gradient can guide around (the others are not smooth in the increment).
GATE_W_CODES = (GateCode.SINGULAR, GateCode.VIOLATION)
#: Workspace codes: the target's walls (a normal from the workspace) or the magnet's room.
WORKSPACE_CODES = (GateCode.OUT_OF_TANK, GateCode.TOO_CLOSE)
#: The increment-space step of the w gradient's forward differences (in units of ``s``).
GRADIENT_STEP = 1.0
#: Gradient parts added to a tangential increment that a curved iso-w boundary refuses.
LIFTS = (0.25, 0.5, 1.0)
#: Shortenings tried last, of the tangential increment.
SHORTENINGS = (0.5, 0.25)


def _capped(s: np.ndarray) -> np.ndarray:
    """``s`` shortened, as a whole, until its position and heading parts are each within the
    speed limits (norm ≤ 1 in increment units): a projected or lifted increment never drives
    faster than the operator may. (Scaled as a whole, not part by part, so that its component
    along the boundary's normal keeps its sign: nothing capped turns into the boundary.)"""
    scale = max(1.0, *(float(np.linalg.norm(s[part])) for part in (slice(0, 3), slice(3, 5))))
    return s / scale


def _commanded(s: np.ndarray) -> list[int]:
    """The coordinates of the increment space in the parts ``s`` moves: position (0–2) when
    its position part is not zero, heading (3–4) when its heading part is not zero."""
    out: list[int] = []
    for part in (range(0, 3), range(3, 5)):
        if np.any(s[list(part)]):
            out += list(part)
    return out


Judge = Callable[[np.ndarray, np.ndarray], GateDecision]
"""The gate's judgement of a new target (position [m], heading), nothing applied."""


class Fixture:
    """Turns a twist into the largest increment of the target the gate accepts.

    Args:
        judge: The gate's judgement of a new target pose (nothing applied).
        workspace: The scene's workspace (``target_normal`` and ``check_target``).
        limits: The speed limits (they also scale the increment space).
        period_s: The control period T [s].
    """

    def __init__(
        self,
        judge: Judge,
        workspace: TankWorkspace | StomachWorkspace,
        limits: SpeedLimits,
        period_s: float,
    ) -> None:
        self.judge = judge
        self.workspace = workspace
        self.limits = limits
        self.period_s = float(period_s)

    # -- the increment space ---------------------------------------------------------------

    def _tangent(self, heading: np.ndarray) -> np.ndarray:
        """(3, 2): the two heading-rotation axes the increment space uses."""
        c = capsule_frame(heading)
        return c[:, :2]

    def _to_s(self, dp: np.ndarray, dtheta: np.ndarray, heading: np.ndarray) -> np.ndarray:
        lin = self.limits.linear_m_s * self.period_s
        ang = self.limits.angular_rad_s * self.period_s
        return np.concatenate([dp / lin, (self._tangent(heading).T @ dtheta) / ang])

    def _from_s(self, s: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lin = self.limits.linear_m_s * self.period_s
        ang = self.limits.angular_rad_s * self.period_s
        return s[:3] * lin, self._tangent(heading) @ s[3:] * ang

    def _pose(self, s: np.ndarray, target_m: np.ndarray, heading: np.ndarray):
        dp, dtheta = self._from_s(s, heading)
        h = rotation_from_vector(dtheta) @ heading
        return target_m + dp, h / np.linalg.norm(h)

    def _judge_s(self, s: np.ndarray, target_m: np.ndarray, heading: np.ndarray) -> GateDecision:
        return self.judge(*self._pose(s, target_m, heading))

    # -- one period ------------------------------------------------------------------------

    def step(
        self,
        linear_m_s: np.ndarray,
        angular_rad_s: np.ndarray,
        target_m: np.ndarray,
        heading: np.ndarray,
    ) -> TeleopStep:
        """The period's increment for a world twist (see :func:`twist_to_world`), judged."""
        v_cmd = np.asarray(linear_m_s, dtype=float)
        w_cmd = np.asarray(angular_rad_s, dtype=float)
        target_m, heading = np.asarray(target_m, float), np.asarray(heading, float)
        limited: LimitedBy | None = None
        v, w = v_cmd.copy(), w_cmd.copy()
        for vec, cap in ((v, self.limits.linear_m_s), (w, self.limits.angular_rad_s)):
            speed = float(np.linalg.norm(vec))
            if speed > cap * (1.0 + 1e-9):
                vec *= cap / speed
                limited = LimitedBy.SPEED
        s = self._to_s(v * self.period_s, w * self.period_s, heading)

        def result(decision, s_applied, why, normal=None, refusal=None) -> TeleopStep:
            if decision is None:
                s_applied = np.zeros(5)
            dp, dtheta = self._from_s(s_applied, heading)
            return TeleopStep(
                v_cmd, w_cmd, dp / self.period_s, dtheta / self.period_s, why, normal,
                decision, refusal,
            )  # fmt: skip

        if not np.any(s):
            return result(None, s, limited)
        # The workspace first: its normal is known without predicting.
        s, wall = self._onto_workspace(s, target_m, heading)
        if wall is not None:
            limited = LimitedBy.WORKSPACE
        first = self._judge_s(s, target_m, heading)
        if first.accepted:
            return result(first, s, limited, wall)
        if first.code in GATE_W_CODES:
            return self._slide_along_w(s, target_m, heading, first, result)
        why = LimitedBy.WORKSPACE if first.code in WORKSPACE_CODES else LimitedBy.GATE
        for k in SHORTENINGS:
            d = self._judge_s(k * s, target_m, heading)
            if d.accepted:
                return result(d, k * s, why, wall, first)
        return result(None, s, why, wall, first)

    def _onto_workspace(
        self, s: np.ndarray, target_m: np.ndarray, heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``s`` with its position part ending inside the target's workspace (the new target
        projected onto it), and the wall's outward normal when the wall limited it."""
        dp, _ = self._from_s(s, heading)
        new = target_m + dp
        if self.workspace.check_target(new) is None:
            return s, None
        inside, normal = self.workspace.project_target(new)
        if normal is None:
            return s, None  # no projection found: the gate refuses and says why
        out = s.copy()
        out[:3] = (inside - target_m) / (self.limits.linear_m_s * self.period_s)
        return out, normal

    def _slide_along_w(self, s, target_m, heading, refusal: GateDecision, result) -> TeleopStep:
        """The whole increment lowers w past the threshold: slide along the iso-w surface
        (its gradient within the commanded parts of ``s``, see the module docstring)."""
        base = self._judge_s(np.zeros(5), target_m, heading)
        w0 = base.w_predicted
        if w0 is None:
            return result(None, s, LimitedBy.GATE, None, refusal)
        grad = np.zeros(5)
        for i in _commanded(s):
            e = np.zeros(5)
            e[i] = GRADIENT_STEP
            d = self._judge_s(e, target_m, heading)
            w = d.w_predicted if d.w_predicted is not None else w0
            grad[i] = (w - w0) / GRADIENT_STEP
        g_norm = float(np.linalg.norm(grad))
        if g_norm < 1e-12:
            return result(None, s, LimitedBy.GATE, None, refusal)
        g = grad / g_norm
        normal = self._position_normal(-g)
        along = float(s @ g)
        # Projected on the tangent (it can lengthen one part while it shortens the other).
        s_t = _capped(s - min(along, 0.0) * g)
        size = float(np.linalg.norm(s_t))
        candidates = [s_t, *(_capped(s_t + lift * size * g) for lift in LIFTS)]
        candidates += [k * s_t for k in SHORTENINGS]
        for c in candidates:
            if not np.any(c):
                continue
            d = self._judge_s(c, target_m, heading)
            if d.accepted:
                return result(d, c, LimitedBy.GATE, normal, refusal)
        return result(None, s, LimitedBy.GATE, normal, refusal)

    def _position_normal(self, direction_s: np.ndarray) -> np.ndarray | None:
        """The position part of an increment-space direction, as a world unit vector."""
        p = direction_s[:3]
        n = float(np.linalg.norm(p))
        if n < 0.1 * float(np.linalg.norm(direction_s)):
            return None
        return p / n
