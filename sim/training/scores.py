"""The scores of one attempt at a drill, from the simulation's samples (one per control period).

:class:`AttemptScorer` takes a :class:`TickSample` per control period while the drill runs
(and the gate's refusals of the trainee's commands as they happen); :meth:`AttemptScorer.scores`
gives the :class:`Scores`:

- ``completed`` (every target found), ``passed`` (within the drill's limit), ``time_s`` (the
  drill's elapsed time), ``target_times_s`` (time from the previous target to each one found);
- ``path_length_m`` of the capsule's true centre, ``mean_speed_m_s`` = path / time;
- ``smoothness``: the **normalized jerk** of the target's path (the position the trainee
  commands), dimensionless, lower is smoother: NJ = √(½ ∫ |d³x/dt³|² dt · D⁵ / L²) with D the
  duration and L the path length (Teulings, Contreras-Vidal, Stelmach & Adler, Exp. Neurol.
  146:159–170, 1997; the duration and amplitude scaling discussed by Hogan & Sternad, J. Motor
  Behav. 41(6):529–534, 2009). Jerk is the third finite difference of the sampled path over the
  period cubed. None when the target never moved;
- gate interventions: ``refusals`` (commands the gate refused: w, workspace, joint limits,
  reach, a violation) and the continuous drive's fixture limits (``state.teleop.limited_by``
  ``gate`` or ``workspace``): ``fixture_limits`` (how many times it began) and
  ``fixture_limited_s``;
- ``min_w_margin``: the lowest w − threshold (nondimensional, the scale of ``state.w``);
- ``wall_contacts`` (how many times a contact began) and ``contact_s``;
- ``heading_sacrificed_s``: time the controller gave heading up to keep force control;
- ``coverage`` (total and per landmark, the landmarks drill) and ``landmarks_complete``.

**The overall score** (0–100, higher is better) weighs completion, speed and safety:

    score = 100 · (0.5 · found/total + 0.3 · speed + 0.2 · safety)

with speed = 1 − time/limit for a completed drill (0 otherwise) and safety = max(0, 1 −
(contact_s + fixture_limited_s) / time_s − 0.05 · refusals): the share of the attempt spent
clear of the walls and of the gate's limits, less a twentieth per refused command. A drill
completed instantly with no contact scores 100; one that found nothing scores at most 20.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from sim.teleop import LimitedBy
from sim.training.drills import Drill, DrillProgress

#: Weights of completion, speed and safety in the overall score (module docstring).
SCORE_WEIGHTS = (0.5, 0.3, 0.2)
#: Safety lost per refused command.
REFUSAL_PENALTY = 0.05
#: What counts as the fixture limiting the drive (the speed limit does not).
FIXTURE_LIMITS = (LimitedBy.GATE, LimitedBy.WORKSPACE)


@dataclass(frozen=True)
class TickSample:
    """What the scorer reads of one control period (SI units, world frame).

    Attributes:
        t_s: Simulation time [s].
        capsule_position_m: True capsule centre [m].
        target_position_m: The commanded target [m].
        w, w_threshold: The singularity metric and the gate's threshold.
        heading_sacrificed: The controller gave heading up this period.
        limited_by: What limited the continuous drive this period (None: nothing, or no drive).
        in_contact: The capsule touched a wall (a contact force acted).
    """

    t_s: float
    capsule_position_m: np.ndarray
    target_position_m: np.ndarray
    w: float
    w_threshold: float
    heading_sacrificed: bool = False
    limited_by: LimitedBy | None = None
    in_contact: bool = False


def tick_sample(sim) -> TickSample:
    """The sample of a :class:`sim.simulation.Simulation` now (true pose, target, w, the
    drive's limit, a wall contact: a contact force acting in the plant's last step)."""
    snap = sim.snapshot()
    teleop = sim.teleop
    return TickSample(
        t_s=snap.t_s,
        capsule_position_m=snap.capsule_position_m,
        target_position_m=snap.target_position_m,
        w=float(snap.w),
        w_threshold=float(snap.w_threshold),
        heading_sacrificed=bool(snap.heading_sacrificed),
        limited_by=None if teleop is None else teleop.limited_by,
        in_contact=bool(np.any(sim.plant.last_force_n.contact != 0.0)),
    )


def observe(sim, drill: Drill, scorer: AttemptScorer) -> DrillProgress:
    """One control period of an attempt on ``sim``: the drill advanced on the capsule's true
    pose, the scorer fed the period's sample; the drill's progress."""
    sample = tick_sample(sim)
    state = sim.plant.state
    progress = drill.update(sample.t_s, state.position_m, state.orientation_wxyz)
    scorer.add(sample)
    return progress


@dataclass(frozen=True)
class Scores:
    """One attempt's scores (module docstring; SI units)."""

    completed: bool
    passed: bool
    found: int
    total: int
    time_s: float
    limit_s: float
    target_times_s: list[float]
    path_length_m: float
    mean_speed_m_s: float
    smoothness: float | None
    refusals: int
    fixture_limits: int
    fixture_limited_s: float
    min_w_margin: float | None
    wall_contacts: int
    contact_s: float
    heading_sacrificed_s: float
    coverage: dict[str, float] | None
    landmarks_complete: int | None
    score: float

    def to_dict(self) -> dict:
        """A JSON-ready dict (the records' metrics)."""
        return asdict(self)


@dataclass
class AttemptScorer:
    """Accumulates one attempt's samples (module docstring)."""

    _t: list[float] = field(default_factory=list)
    _capsule: list[np.ndarray] = field(default_factory=list)
    _target: list[np.ndarray] = field(default_factory=list)
    _margin: float = math.inf
    _sacrificed_s: float = 0.0
    _limited_s: float = 0.0
    _limits: int = 0
    _contact_s: float = 0.0
    _contacts: int = 0
    _last: TickSample | None = None
    refusals: int = 0

    def add(self, sample: TickSample) -> None:
        """One control period's sample (time must not run backwards)."""
        last = self._last
        dt = 0.0 if last is None else max(0.0, sample.t_s - last.t_s)
        self._t.append(float(sample.t_s))
        self._capsule.append(np.asarray(sample.capsule_position_m, float))
        self._target.append(np.asarray(sample.target_position_m, float))
        if math.isfinite(sample.w) and math.isfinite(sample.w_threshold):
            self._margin = min(self._margin, sample.w - sample.w_threshold)
        limited = sample.limited_by in FIXTURE_LIMITS
        if last is not None:  # each period's state counts for the time since the last sample
            self._sacrificed_s += dt * last.heading_sacrificed
            self._limited_s += dt * (last.limited_by in FIXTURE_LIMITS)
            self._contact_s += dt * last.in_contact
        if limited and (last is None or last.limited_by not in FIXTURE_LIMITS):
            self._limits += 1
        if sample.in_contact and (last is None or not last.in_contact):
            self._contacts += 1
        self._last = sample

    def refused(self) -> None:
        """The gate refused one of the trainee's commands."""
        self.refusals += 1

    def scores(self, progress: DrillProgress) -> Scores:
        """The scores at ``progress`` (the drill's, at the attempt's end)."""
        capsule = np.array(self._capsule).reshape(-1, 3)
        path = float(np.linalg.norm(np.diff(capsule, axis=0), axis=1).sum()) if len(capsule) else 0
        time_s = float(progress.elapsed_s)
        completed = progress.found >= progress.total
        found_at = list(progress.found_at_s)
        target_times = [float(x) for x in np.diff([0.0, *found_at])]
        coverage = progress.coverage
        landmarks = None
        if coverage is not None:
            landmarks = sum(v >= 0.9 for k, v in coverage.items() if k != "total")
        partial = dict(
            completed=completed,
            passed=bool(progress.passed),
            found=int(progress.found),
            total=int(progress.total),
            time_s=time_s,
            limit_s=float(progress.limit_s),
            target_times_s=target_times,
            path_length_m=path,
            mean_speed_m_s=path / time_s if time_s > 0 else 0.0,
            smoothness=normalized_jerk(np.array(self._t), np.array(self._target).reshape(-1, 3)),
            refusals=self.refusals,
            fixture_limits=self._limits,
            fixture_limited_s=self._limited_s,
            min_w_margin=None if self._margin == math.inf else float(self._margin),
            wall_contacts=self._contacts,
            contact_s=self._contact_s,
            heading_sacrificed_s=self._sacrificed_s,
            coverage=coverage,
            landmarks_complete=landmarks,
        )
        return Scores(**partial, score=overall_score(**partial))


def overall_score(
    *,
    found: int,
    total: int,
    completed: bool,
    time_s: float,
    limit_s: float,
    contact_s: float,
    fixture_limited_s: float,
    refusals: int,
    **_: object,
) -> float:
    """The documented overall score, 0–100 (module docstring)."""
    w_done, w_speed, w_safe = SCORE_WEIGHTS
    done = found / total if total else 0.0
    speed = max(0.0, 1.0 - time_s / limit_s) if completed and limit_s > 0 else 0.0
    exposed = (contact_s + fixture_limited_s) / time_s if time_s > 0 else 0.0
    safety = max(0.0, 1.0 - exposed - REFUSAL_PENALTY * refusals)
    return 100.0 * (w_done * done + w_speed * speed + w_safe * safety)


def normalized_jerk(t_s: np.ndarray, path_m: np.ndarray) -> float | None:
    """Normalized jerk (Teulings et al. 1997; module docstring) of a path sampled at uniform
    times ``t_s`` [s], (n, 3) positions [m]; None with fewer than four samples or no motion."""
    t = np.asarray(t_s, float)
    x = np.asarray(path_m, float).reshape(-1, 3)
    if len(t) < 4:
        return None
    length = float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())
    duration = float(t[-1] - t[0])
    if length <= 1e-12 or duration <= 0.0:
        return None
    dt = duration / (len(t) - 1)
    jerk = np.diff(x, n=3, axis=0) / dt**3
    integral = float(np.einsum("ij,ij->", jerk, jerk)) * dt
    return math.sqrt(0.5 * integral * duration**5 / length**2)
