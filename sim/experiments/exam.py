"""``python -m sim.experiments exam --out DIR [--seed N] [--stomach VARIANT]``: the autonomous
coverage exam in the closed loop (localization noise, the distorted truth field by default).

The run: the capsule lifts off and settles at the lumen's roomiest point (``settle_s``, not
counted); the exam then starts (t = 0): the planner plans from the loop's state, the tour plays as
the simulation's preset, the session adds coverage from the capsule's true pose at the camera
node's rate, pauses and re-plans as the loop needs (:mod:`sim.scenario.exam.session`), until the
goals are met, nothing more can be planned, or ``time_limit_s``.

``metrics.json`` keys: ``coverage_fraction``, ``landmark_coverage`` (six), ``time_to_90_s``,
``time_to_95_s`` (and ``time_to_97_s``, the moonshot's; null if never reached),
``exam_seconds``, ``w_min`` (realized, over the exam),
``gate_refusals`` (samples of the played tours the simulation's gate refuses when each tour
is re-judged before it plays: :meth:`ExamSession.check_tour`), ``planner_gate_refusals``
(candidate poses and leg samples the gate refused while planning, avoided by the plan),
``position_error_mm_mean`` (true position to the reference), ``wall_contacts`` (times the
capsule came within ``CONTACT_GAP_M`` of the wall), ``wall_seconds`` (time in contact),
``left_lumen`` (the true centre outside the wall at any tick), ``w_below_threshold_s``,
``homings`` (times no tour left the capsule's pose and it went home to plan again), the
plan's figures and the run's wall time and real-time factor. ``coverage.png``: coverage against
time, total and per landmark, each landmark's completion marked.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sim.experiments.runner import RunSettings
from sim.plant.fields import FieldModel
from sim.scenario.exam.session import ExamPhase, ExamSession, ExamSettings

#: A capsule surface this close to the wall counts as touching it [m].
CONTACT_GAP_M = 0.0005
#: Longest simulated exam [s] (the issue's 5 minutes).
TIME_LIMIT_S = 300.0


@dataclass(frozen=True)
class ExamSpec:
    """One exam run.

    Attributes:
        variant: Stomach variant (0 = the default phantom), or the stand-in when negative.
        seed: Seed of the noise.
        noise_mm: Localization noise σ per axis [mm].
        localization_hz: Sensor rate [Hz].
        field: The truth field.
        settle_s: Lift-off and settling before the exam [s].
        time_limit_s: Longest exam [s].
    """

    variant: int = 0
    seed: int = 0
    noise_mm: float = 0.5
    localization_hz: float = 90.0
    field: str = FieldModel.DISTORTED.value
    settle_s: float = 12.0
    time_limit_s: float = TIME_LIMIT_S


def run_exam(spec: ExamSpec, out: Path | None = None) -> dict:
    """Run one exam; its metrics (and the plot in ``out`` when given). May raise."""
    from sim.scenario.exam.scenes import exam_planner, exam_simulation

    wall0 = time.perf_counter()
    settings = RunSettings(
        localization_hz=spec.localization_hz,
        noise_std_m=spec.noise_mm / 1e3,
        field_model=FieldModel(spec.field),
        seed=spec.seed,
    )
    sim, lumen = exam_simulation(spec.variant, settings)
    planner = exam_planner(spec.variant, sim, lumen)
    setup_s = time.perf_counter() - wall0
    lumen = planner.lumen
    period = sim.config.controller.period_s
    # The start pose, through the gate like every motion (its prediction is the gate's basis).
    start = sim.gate_target(planner.home_m, np.array([0.0, 0.0, -1.0]))
    if not start.accepted:
        raise RuntimeError(f"the exam's start pose is refused by the gate: {start.reason}")
    for _ in range(round(spec.settle_s / period)):
        sim.step_control()
    session = ExamSession(planner, ExamSettings())
    session.start()
    t0 = sim.t_s
    plan_wall = 0.0
    rec = _Recorder(lumen, sim.config.gate.w_threshold)
    sim_wall0 = time.perf_counter()
    while sim.t_s - t0 < spec.time_limit_s:
        if session.phase is ExamPhase.REPLAN:
            start = time.perf_counter()
            session.replan(sim)
            plan_wall += time.perf_counter() - start
        if session.phase is ExamPhase.DONE:
            break
        sim.step_control()
        session.tick(sim)
        rec.record(sim, t0, session)
    sim_wall = time.perf_counter() - sim_wall0 - plan_wall
    metrics = rec.metrics(session, sim.t_s - t0)
    first = session.plans[0] if session.plans else None
    metrics.update(
        {
            "spec": asdict(spec),
            "plans": len(session.plans),
            "views_planned": sum(len(p.views) for p in session.plans),
            "first_plan_total": first.planned_total if first else 0.0,
            "first_plan_landmarks": _named(lumen, first.planned_landmarks) if first else {},
            "first_plan_tour_s": first.tour.duration_s if first else 0.0,
            "reachable_total": first.reachable_total if first else 0.0,
            "reachable_landmarks": _named(lumen, first.reachable_landmarks) if first else {},
            "atlas_refusals": planner.atlas_refusals(),
            "candidates": len(planner.candidates),
            "setup_wall_s": setup_s,
            "planning_wall_s": plan_wall,
            "loop_wall_s": sim_wall,
            "run_wall_s": time.perf_counter() - wall0,
            "realtime_factor": (sim.t_s - t0) / max(sim_wall, 1e-9),
        }
    )
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        rec.plot(out / "coverage.png", spec, metrics)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


def _named(lumen, values) -> dict[str, float]:
    return {name: float(v) for name, v in zip(lumen.scene.landmarks, values, strict=True)}


def _from_gate(code: str) -> bool:
    """Whether a planner refusal code (``code`` or ``leg_MODE:code``) is the gate's."""
    from sim.gate import GateCode
    from sim.scenario.exam.gating import ENVELOPE, MARGIN

    return code.rsplit(":", 1)[-1] in {*(c.value for c in GateCode), MARGIN, ENVELOPE}


class _Recorder:
    """Per-tick figures of an exam, and its metrics."""

    def __init__(self, lumen, w_threshold: float) -> None:
        self.lumen = lumen
        self.w_threshold = w_threshold
        self.t: list[float] = []
        self.err: list[float] = []
        self.w: list[float] = []
        self.gap: list[float] = []
        self.inside: list[bool] = []
        self.cov_t: list[float] = []
        self.cov_total: list[float] = []
        self.cov_lm: list[list[float]] = []
        self._last_cov = -1.0

    def record(self, sim, t0: float, session: ExamSession) -> None:
        snap = sim.snapshot()
        t = snap.t_s - t0
        p = snap.capsule_position_m
        self.t.append(t)
        self.err.append(float(np.linalg.norm(p - snap.target_position_m)))
        self.w.append(float(snap.w))
        self.gap.append(float(self.lumen.capsule_clearance_m(p, snap.capsule_heading)[0]))
        self.inside.append(bool(self.lumen.signed_distance_m(p[None])[0] < 0.0))
        total = session.coverage.total
        if total != self._last_cov or not self.cov_t:
            self._last_cov = total
            self.cov_t.append(t)
            self.cov_total.append(total)
            self.cov_lm.append(list(session.coverage.landmarks().values()))

    def metrics(self, session: ExamSession, exam_s: float) -> dict:
        t = np.asarray(self.t)
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        contact = np.asarray(self.gap) <= CONTACT_GAP_M
        starts = contact[1:] & ~contact[:-1]
        onsets = int(np.count_nonzero(starts) + (1 if contact[:1].any() else 0))
        cov_t, cov = np.asarray(self.cov_t), np.asarray(self.cov_total)

        def first_time(level: float) -> float | None:
            hit = np.flatnonzero(cov >= level)
            return float(cov_t[hit[0]]) if len(hit) else None

        w = np.asarray(self.w)
        refusals: dict[str, int] = {}
        for plan in session.plans:
            for k, v in plan.refusals.items():
                refusals[k] = refusals.get(k, 0) + v
        gate_codes = {k: v for k, v in refusals.items() if _from_gate(k)}
        return {
            "coverage_fraction": session.coverage.total,
            "landmark_coverage": session.coverage.landmarks(),
            "landmarks_complete": session.checklist(),
            "time_to_90_s": first_time(0.90),
            "time_to_95_s": first_time(0.95),
            "time_to_97_s": first_time(0.97),
            "exam_seconds": float(exam_s),
            "goals_met": session.goals_met(),
            "w_min": float(w.min()) if len(w) else math.nan,
            "w_threshold": self.w_threshold,
            "w_below_threshold_s": float(np.count_nonzero(w < self.w_threshold) * dt),
            "gate_refusals": session.gate_refusals,
            "homings": session.homings,
            "planner_gate_refusals": int(sum(gate_codes.values())),
            "refusals_by_code": refusals,
            "position_error_mm_mean": float(np.mean(self.err) * 1e3) if self.err else math.nan,
            "position_error_mm_max": float(np.max(self.err) * 1e3) if self.err else math.nan,
            "wall_contacts": onsets,
            "wall_seconds": float(np.count_nonzero(contact) * dt),
            "min_wall_gap_mm": float(np.min(self.gap) * 1e3) if self.gap else math.nan,
            "left_lumen": bool(not all(self.inside)),
        }

    def plot(self, path: Path, spec: ExamSpec, metrics: dict) -> None:
        from sim.experiments.plots import _plt

        plt = _plt()
        fig, ax = plt.subplots(figsize=(9, 4.8), dpi=110)
        t = np.asarray(self.cov_t)
        lm = np.asarray(self.cov_lm)
        ax.plot(t, 100 * np.asarray(self.cov_total), "k-", lw=2.2, label="total")
        for k, name in enumerate(self.lumen.scene.landmarks):
            (line,) = ax.plot(t, 100 * lm[:, k], lw=1.2, label=name)
            done = np.flatnonzero(lm[:, k] >= 0.90)
            if len(done):
                ax.plot(t[done[0]], 100 * lm[done[0], k], "o", color=line.get_color(), ms=6)
        for level in (90, 95):
            ax.axhline(level, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("exam time [s]")
        ax.set_ylabel("mucosa seen [%]")
        ax.set_ylim(0, 101)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        ax.set_title(
            f"coverage exam, stomach variant {spec.variant}, seed {spec.seed}: "
            f"{100 * metrics['coverage_fraction']:.1f} % in {metrics['exam_seconds']:.0f} s "
            "(dots: landmark complete, ≥ 90 %)"
        )
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
