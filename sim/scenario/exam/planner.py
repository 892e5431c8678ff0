"""The coverage planner: which capsule poses see the whole mucosa, in which order, how fast.

1. **Candidates** (:mod:`sim.scenario.exam.views`): grid positions in the lumen × headings over
   the sphere, kept where the capsule clears the wall by ``margin_m``; each pose's faces by the
   camera's rule.
2. **Headings the arm can give.** A heading atlas: for every candidate heading, the holding
   configuration at the lumen's roomiest point, predicted by the gate by continuation over the
   sphere from the hover (so each prediction starts next to the previous one). Headings the gate
   refuses there (w, joint limits, no solution) are dropped with their reason; the others
   start every later prediction of a pose with that heading, and their w is the preference
   (higher w, more margin: the cover prefers such poses at equal gain).
3. **Cover** (:mod:`sim.scenario.exam.cover`): weighted greedy set cover; each chosen pose is
   judged by the gate (:mod:`sim.scenario.exam.gating`); where the prediction gives up heading,
   the pose the arm reaches replaces the wished one and is scored anew.
4. **Tour** (:mod:`sim.scenario.exam.tour`): order, clear paths, timeline; every leg is sampled
   (≤ ``segment_step_s`` of its timeline) and each sample judged by the gate by continuation
   from the previous one, with the capsule's clearance at its heading checked too. A leg is
   tried four ways (heading slerped along it, turned first, turned last, turned straight down
   for the move); a view no leg reaches is retried after the next views (from another
   configuration) and dropped after :data:`MAX_RETRIES`.

Re-planning after a pause or a detour calls :meth:`ExamPlanner.plan` again with what has been
seen: candidates, atlas and graph are kept; only cover and tour are redone.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.arm.model import ArmMagnet
from sim.camera import ViewingLimits
from sim.gate import GateLimits
from sim.params import Params
from sim.scenario.exam.cover import CoverTargets, fractions, greedy_cover
from sim.scenario.exam.gating import (
    WRIST,
    PoseGate,
    PoseVerdict,
    crosses_wrist_singularity,
    near_wrist_singularity,
)
from sim.scenario.exam.lumen import Lumen
from sim.scenario.exam.tour import ExamTour, FreeSpaceGraph, TourTiming, angle, order_views
from sim.scenario.exam.views import (
    ViewComputer,
    ViewSet,
    free_positions,
    lens_pose,
    sphere_directions,
)
from sim.scenario.maneuvers import _slerp

#: Times a view that no leg reaches is retried from later views of the tour.
MAX_RETRIES = 2
#: A reached heading this far from the wished one makes the pose a replacement [rad].
REPLACE_ANGLE_RAD = math.radians(8.0)


@dataclass(frozen=True)
class PlannerSettings:
    """Knobs of the planner (SI units).

    Attributes:
        graph_spacing_m: Spacing of the travel graph's grid [m].
        view_spacing_m: Spacing of the candidate positions' grid [m].
        n_headings: Candidate headings over the sphere.
        margin_m: Gap kept between the capsule and the wall at every pose and along paths [m].
        targets: When the cover is good enough.
        timing: Speeds of the tour.
        w_margin: The plan keeps w ≥ threshold · (1 + w_margin): twice the threshold by
            default, because the realized w dips below the predicted one where the wrist is
            near its singularity and the noise shakes it (measured: to a fifth of it at a
            predicted w of 2.5 with 0.5 mm noise).
        segment_step_s: Largest time between gated samples of a leg [s].
    """

    graph_spacing_m: float = 0.009
    view_spacing_m: float = 0.012
    n_headings: int = 32
    margin_m: float = 0.004
    targets: CoverTargets = field(default_factory=CoverTargets)
    timing: TourTiming = field(default_factory=TourTiming)
    w_margin: float = 1.0
    segment_step_s: float = 0.5


@dataclass(frozen=True)
class PlannedView:
    """A pose of the tour: where, which heading the arm gives there, and its holding q."""

    position_m: np.ndarray
    heading: np.ndarray
    q_rad: np.ndarray
    w: float
    faces: np.ndarray


@dataclass(frozen=True)
class ExamPlan:
    """A plan: the tour, its views, what they cover, and how the plan was found.

    Attributes:
        tour: The reference to play.
        views: The views in tour order.
        planned_total: Area fraction covered by the views (with what was seen before).
        planned_landmarks: The same per landmark (in the scene's landmark order).
        reachable_total: Area fraction that any gated candidate sees (the plan's ceiling).
        reachable_landmarks: The same per landmark.
        refusals: Gate refusals met while planning, by code.
        w_min: Smallest predicted w over every gated sample of the tour.
        planning_s: Wall time of the plan [s].
        gate_calls: Predictions made for this plan.
    """

    tour: ExamTour
    views: list[PlannedView]
    planned_total: float
    planned_landmarks: list[float]
    reachable_total: float
    reachable_landmarks: list[float]
    refusals: dict[str, int]
    w_min: float
    planning_s: float
    gate_calls: int


@dataclass
class _Atlas:
    q: list[np.ndarray | None]
    verdicts: list[PoseVerdict]


class ExamPlanner:
    """Plans coverage exams of one lumen with one arm (module docstring).

    Args:
        lumen: The water volume and its mucosa.
        arm, params: The system.
        gate_limits: The backend's gate limits.
        q_home_rad: A configuration holding the capsule near the lumen (the hover), where the
            heading atlas starts.
        settings: The planner's knobs.
        limits: When a face counts as seen (the camera's).
        weights: W the controller runs with.
        magnet_clear: Extra magnet check (e.g. the body envelope), see :class:`PoseGate`.
        view_cache: An ``.npz`` holding the candidate views of this lumen and these settings
            (read if present, written if not); None = computed every time.
    """

    def __init__(
        self,
        lumen: Lumen,
        arm: ArmMagnet,
        params: Params,
        gate_limits: GateLimits,
        q_home_rad: np.ndarray,
        settings: PlannerSettings = PlannerSettings(),
        limits: ViewingLimits | None = None,
        weights: np.ndarray | None = None,
        magnet_clear=None,
        view_cache: Path | None = None,
    ) -> None:
        self.lumen, self.settings = lumen, settings
        self.gate = PoseGate(arm, params, gate_limits, settings.w_margin, weights, magnet_clear)
        self.views = ViewComputer(lumen, limits or ViewingLimits())
        s = settings
        nodes = free_positions(lumen, s.graph_spacing_m, s.margin_m)
        self.graph = FreeSpaceGraph(lumen, nodes, s.graph_spacing_m, s.margin_m)
        self.headings = sphere_directions(s.n_headings)
        self.q_home = np.asarray(q_home_rad, dtype=float)
        sd = lumen.signed_distance_m(nodes)
        self.home_m = nodes[int(np.argmin(sd))]  # the roomiest node
        self.atlas = self._heading_atlas()
        positions = free_positions(lumen, s.view_spacing_m, s.margin_m)
        if view_cache is not None and Path(view_cache).is_file():
            every = ViewComputer.load(view_cache)
        else:
            every = self.views.view_set(positions, self.headings, s.margin_m)
            if view_cache is not None:
                tmp = Path(view_cache).with_suffix(f".{os.getpid()}.tmp.npz")
                with contextlib.suppress(OSError):
                    self.views.save(every, tmp)
                    tmp.replace(view_cache)
        # Only headings the arm gives (the atlas) stay candidates.
        held = np.array([q is not None for q in self.atlas.q])
        self.candidates: ViewSet = every.subset(held[self._nearest_heading(every.headings)])
        self._heading_of = self._nearest_heading(self.candidates.headings)
        union = np.asarray(self.candidates.seen.sum(axis=0)).ravel() > 0
        self.reachable = union

    # -- step 2: the headings the arm can give ---------------------------------------------

    def _heading_atlas(self) -> _Atlas:
        h = self.headings
        n = len(h)
        q: list[np.ndarray | None] = [None] * n
        verdicts: list[PoseVerdict | None] = [None] * n
        down = np.array([0.0, 0.0, -1.0])
        order = sorted(range(n), key=lambda j: angle(h[j], down))
        solved: list[int] = []
        for j in order:
            if solved:  # start from the nearest solved heading, walked there in 20° steps
                k = min(solved, key=lambda i: angle(h[i], h[j]))
                start, h_from = q[k], h[k]
            else:
                start, h_from = self.q_home, down
            steps = max(1, int(math.ceil(angle(h_from, h[j]) / math.radians(20.0))))
            v = None
            for m in range(1, steps + 1):
                v = self.gate.check(start, self.home_m, _slerp(h_from, h[j], m / steps))
                if v.q_rad is None:
                    break
                start = v.q_rad
            verdicts[j] = v
            if v is not None and v.ok and angle(v.heading, h[j]) < REPLACE_ANGLE_RAD:
                q[j] = v.q_rad
                solved.append(j)
        return _Atlas(q, verdicts)  # type: ignore[arg-type]

    def _nearest_heading(self, headings: np.ndarray) -> np.ndarray:
        return np.argmax(np.asarray(headings) @ self.headings.T, axis=1)

    def atlas_refusals(self) -> dict[str, int]:
        """Why headings were dropped from the atlas, by code."""
        out = Counter()
        for q, v in zip(self.atlas.q, self.atlas.verdicts, strict=True):
            if q is None:
                out[
                    "heading_given_up" if v is not None and v.ok else (v.code if v else "none")
                ] += 1
        return dict(out)

    # -- steps 3 and 4 ----------------------------------------------------------------------

    def plan(
        self,
        q_rad: np.ndarray,
        position_m: np.ndarray,
        heading: np.ndarray,
        seen: np.ndarray | None = None,
    ) -> ExamPlan:
        """A plan from the current configuration and capsule pose, given the faces seen."""
        start_time = time.perf_counter()
        calls0 = self.gate.calls
        scene = self.lumen.scene
        areas, labels, n_lm = scene.face_areas_m2, scene.face_landmarks, len(scene.landmarks)
        cand = self.candidates
        refusals: Counter = Counter()
        accepted: dict[int, PlannedView] = {}
        replacements: dict[int, PlannedView] = {}
        next_id = [len(cand)]
        w_pref = self._preference()

        faces_of = cand.faces

        def admit(i: int):
            p, h = cand.positions_m[i], cand.headings[i]
            v = self.gate.check(self.atlas.q[self._heading_of[i]], p, h)
            if not v.ok:
                refusals[v.code] += 1
                return False, None, None
            if angle(v.heading, h) > REPLACE_ANGLE_RAD:
                gap = self.lumen.capsule_clearance_m(p, v.heading)[0]
                if gap < self.settings.margin_m:
                    refusals["wall"] += 1
                    return False, None, None
                faces = self.views.seen_from(
                    lens_pose(self.lumen, p, v.heading), self.views.near_faces(p)
                )
                rid = next_id[0]
                next_id[0] += 1
                replacements[rid] = PlannedView(p, v.heading, v.q_rad, float(v.w), faces)
                return True, rid, faces
            accepted[i] = PlannedView(p, h, v.q_rad, float(v.w), faces_of(i))
            return True, None, None

        result = greedy_cover(
            faces_of, len(cand), areas, labels, n_lm, self.settings.targets,
            preference=w_pref, admit=admit, already=seen,
        )  # fmt: skip
        chosen = [accepted[i] if i in accepted else replacements[i] for i in result.chosen]
        tour, in_order, w_min = self._tour(q_rad, position_m, heading, chosen, refusals)
        covered = np.zeros(scene.n_faces, bool) if seen is None else seen.copy()
        for v in in_order:
            covered[v.faces] = True
        total, per = fractions(covered, areas, labels, n_lm)
        reach = self.reachable | (covered if seen is not None else False)
        r_total, r_per = fractions(reach, areas, labels, n_lm)
        return ExamPlan(
            tour, in_order, total, per, r_total, r_per, dict(refusals), w_min,
            time.perf_counter() - start_time, self.gate.calls - calls0,
        )  # fmt: skip

    def _preference(self) -> np.ndarray:
        """Per candidate: 1 at the best w of the atlas, down to 0.7 at the plan's w."""
        w = np.array([v.w if (q is not None and v.w) else 0.0 for q, v in
                      zip(self.atlas.q, self.atlas.verdicts, strict=True)])  # fmt: skip
        w_best = max(float(w.max()), self.gate.w_plan * 1.01)
        x = np.clip((w[self._heading_of] - self.gate.w_plan) / (w_best - self.gate.w_plan), 0, 1)
        return 0.7 + 0.3 * x

    def _tour(self, q_rad, position_m, heading, chosen: list[PlannedView], refusals: Counter):
        timing = self.settings.timing
        start = PlannedView(np.asarray(position_m, float), np.asarray(heading, float),
                            np.asarray(q_rad, float), math.nan, np.zeros(0, np.int64))  # fmt: skip
        pts = [start] + chosen
        node = np.array([self.graph.nearest_node(v.position_m) for v in pts])
        dist, pred = self.graph.distances(node)
        n = len(pts)
        cost = np.full((n, n), np.inf)
        for i in range(n):
            for j in range(n):
                if i != j:
                    d = dist[i, node[j]] + np.linalg.norm(
                        pts[i].position_m - self.graph.nodes_m[node[i]]
                    )
                    cost[i, j] = timing.leg_s(d, angle(pts[i].heading, pts[j].heading))
        order = order_views(np.where(np.isfinite(cost), cost, 1e6))
        times, positions, headings = [0.0], [start.position_m], [start.heading]
        view_times, view_ids, in_order = [], [], []
        here, q, w_min = 0, start.q_rad, math.inf
        # Views no leg reached from where the tour was are retried from later views (the
        # arm's configuration there differs); each is dropped after MAX_RETRIES.
        queue = list(order[1:])
        tries: Counter = Counter()
        while queue:
            j = queue.pop(0)
            path = self.graph.path(
                pts[here].position_m, pts[j].position_m, pred[here], node[here], node[j]
            )
            leg = None
            if path is None:
                refusals["no_path"] += 1
            else:
                leg = self._gated_leg(q, path, pts[here].heading, pts[j].heading, times[-1],
                                      refusals)  # fmt: skip
            if leg is None:
                tries[j] += 1
                if tries[j] <= MAX_RETRIES and queue:
                    queue.insert(min(len(queue), 2), j)  # after the next view or two
                else:
                    refusals["view_dropped"] += 1
                continue
            t_k, p_k, h_k, q, w_leg = leg
            w_min = min(w_min, w_leg)
            times += t_k
            positions += p_k
            headings += h_k
            view_times.append(times[-1])
            view_ids.append(j)
            in_order.append(pts[j])
            times.append(times[-1] + timing.dwell_s)
            positions.append(pts[j].position_m)
            headings.append(pts[j].heading)
            here = j
        tour = ExamTour(
            np.array(times), np.array(positions), np.array(headings),
            np.array(view_times), tuple(view_ids),
        )  # fmt: skip
        return tour, in_order, w_min

    def _gated_leg(self, q0, path, h0: np.ndarray, h1: np.ndarray, t0: float, refusals: Counter):
        """Knots of a leg along ``path`` (after ``t0``) turning ``h0`` → ``h1``, gated; or None.

        Tries the heading slerped along the path, turned before moving, turned after, and
        turned to straight down (the hover's heading) for the move."""
        timing = self.settings.timing
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        length = float(seg.sum())
        turn = angle(h0, h1)
        cum = np.concatenate([[0.0], np.cumsum(seg)]) / max(length, 1e-12)
        down = np.array([0.0, 0.0, -1.0])
        for mode in ("along", "first", "last", "via_down"):
            if mode != "along" and turn < math.radians(5.0):
                break
            knots_s: list[float] = []  # (time from t0, position, heading) per knot
            knots_p, knots_h = [], []
            if mode == "along":
                total = timing.leg_s(length, turn)
                for c, p in zip(cum[1:], path[1:], strict=True):
                    knots_s.append(c * total)
                    knots_p.append(p)
                    knots_h.append(_slerp(h0, h1, c))
            elif mode == "via_down":  # the hover's heading, where w is largest, in between
                t_a, t_move = timing.leg_s(0.0, angle(h0, down)), timing.leg_s(length, 0.0)
                t_b = timing.leg_s(0.0, angle(down, h1))
                knots_s.append(t_a)
                knots_p.append(path[0])
                knots_h.append(down)
                for c, p in zip(cum[1:], path[1:], strict=True):
                    knots_s.append(t_a + c * t_move)
                    knots_p.append(p)
                    knots_h.append(down)
                knots_s.append(t_a + t_move + t_b)
                knots_p.append(path[-1])
                knots_h.append(h1)
            else:
                t_turn = timing.leg_s(0.0, turn)
                t_move = timing.leg_s(length, 0.0)
                hold = path[0] if mode == "first" else path[-1]
                move_h = h1 if mode == "first" else h0
                moves = [(c * t_move, p, move_h) for c, p in zip(cum[1:], path[1:], strict=True)]
                if mode == "first":
                    seq = [(t_turn, hold, h1)] + [(t_turn + a, b, c) for a, b, c in moves]
                else:
                    seq = moves + [(t_move + t_turn, hold, h1)]
                for a, b, c in seq:
                    knots_s.append(a)
                    knots_p.append(b)
                    knots_h.append(c)
            result = self._check_leg(q0, path[0], h0, knots_s, knots_p, knots_h)
            if isinstance(result, str):
                refusals[f"leg_{mode}:{result}"] += 1
            else:
                q, w_min = result
                return [t0 + s for s in knots_s], knots_p, knots_h, q, w_min
        return None

    def _check_leg(self, q0, p0, h0, knots_s, knots_p, knots_h):
        """Gate every ≤ segment_step_s of the leg by continuation: (q at the end, w min), or the
        code of the first refusal."""
        step = self.settings.segment_step_s
        q, w_min = q0, math.inf
        w_leg = None
        # A leg may start closer to the wall than the margin (the capsule resting on it): it
        # must then not get closer.
        start_gap = float(self.lumen.capsule_clearance_m(p0, h0)[0])
        floor = min(0.5 * self.settings.margin_m, start_gap - 1e-4)
        t_prev, p_prev, h_prev = 0.0, np.asarray(p0, float), np.asarray(h0, float)
        for t, p, h in zip(knots_s, knots_p, knots_h, strict=True):
            n = max(1, int(math.ceil((t - t_prev) / step)))
            for k in range(1, n + 1):
                s = k / n
                ps = p_prev + s * (p - p_prev)
                hs = _slerp(h_prev, h, s)
                if self.lumen.capsule_clearance_m(ps, hs)[0] < floor:
                    return "wall"
                v = self.gate.check(q, ps, hs)
                if not v.ok:
                    if w_leg is None:  # the start's w under the operator's gate, once
                        start = self.gate.judge(q0, p0, h0)
                        w_leg = start.w_gate if start.accepted else math.inf
                    if not self.gate.escapes(v, q, ps, hs, q0, w_leg):
                        return v.code
                if crosses_wrist_singularity(q, v.q_rad) and not near_wrist_singularity(q0):
                    return WRIST  # between two samples, through q5 = kπ: both may look clear
                q, w_min = v.q_rad, min(w_min, float(v.w))
            t_prev, p_prev, h_prev = t, np.asarray(p, float), np.asarray(h, float)
        return q, w_min
