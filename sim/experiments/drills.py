"""``python -m sim.experiments drills --seeds N --out DIR [--drill NAME ...]``: the expert's
reference on each drill, run autonomously in the closed loop (localization noise, the distorted
truth field: the backend's defaults), scored like a trainee's attempt.

The experts:

- ``compass``: a planned path: straight to each compass point in turn at
  :data:`EXPERT_SPEED_M_S` (the continuous drive, through the gate's fixture), slowing in
  proportion to the distance over its last :data:`APPROACH_M`, then holding until the point
  counts as reached;
- ``numbers``: a planned path to a view of each marker (:func:`marker_view`) by way of the
  home point (the lumen's roomiest: no fold stands between it and any marker), position and
  heading driven together through the fixture, which slides along the walls; the heading is
  steered by the true heading (what the camera shows), heading being open loop;
- ``landmarks``: the autonomous exam's planner and session (:mod:`sim.scenario.exam`), the
  drill watching.

Each run starts after the lift-off (:data:`SETTLE_S`, not counted). ``DIR/metrics.json``: per
drill, each seed's scores (:class:`sim.training.scores.Scores`) and
``drill_reference_<name>_s``: seed 0's time [s] (null if the reference did not pass).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from sim.gate import JogFrame
from sim.training.drills import DrillName, drill_spec, make_drill
from sim.training.scores import AttemptScorer, Scores, observe

#: The expert's top speed [m/s] (the twist's speed limit is raised to it).
EXPERT_SPEED_M_S = 0.03
#: The expert slows over this last distance [m].
APPROACH_M = 0.01
#: Closer than this the expert stops driving [m].
STOP_M = 0.0003
#: The expert's heading gain [1/s] and top turn rate [rad/s].
HEADING_GAIN_PER_S = 2.0
TURN_RAD_S = 0.5
#: The lens's distance from a marker at its square view [m].
VIEW_M = 0.025
#: The expert views a marker within this angle of the wall's normal [deg].
VIEW_CONE_DEG = 50.0
DOWN = np.array([0.0, 0.0, -1.0])
#: The target this close to the home point has passed it [m].
HUB_M = 0.002
#: Lift-off and settling before the drill starts [s].
SETTLE_S = 12.0


def _simulation(scene, seed: int):
    from sim.simulation import Simulation, SimulationConfig
    from sim.teleop import SpeedLimits

    config = SimulationConfig(seed=seed, scene=scene, teleop=SpeedLimits(EXPERT_SPEED_M_S))
    sim = Simulation(config=config)
    for _ in range(round(SETTLE_S / sim.config.controller.period_s)):
        sim.step_control()
    return sim


def _twist_toward(sim, goal_m: np.ndarray, heading_goal: np.ndarray | None = None) -> None:
    """One period of the expert's hand: the target toward ``goal_m`` and, by what the camera
    shows (the true heading: heading is open loop), its heading toward ``heading_goal``; through
    the fixture."""
    error = goal_m - sim.target_position_m
    d = float(np.linalg.norm(error))
    v = np.zeros(3) if d < STOP_M else error / d * EXPERT_SPEED_M_S * min(1.0, d / APPROACH_M)
    w = np.zeros(3)
    if heading_goal is not None:
        axis = np.cross(sim.plant.state.heading, heading_goal)
        w = HEADING_GAIN_PER_S * axis
        n = float(np.linalg.norm(w))
        if n > TURN_RAD_S:
            w *= TURN_RAD_S / n
    if np.any(v) or np.any(w):
        sim.gate_twist(JogFrame.WORLD, v, w)
    else:
        sim.end_twist()


def marker_view(drill, marker) -> tuple[np.ndarray, np.ndarray]:
    """The capsule's centre [m] and heading from which the expert looks at ``marker``: the lens
    :data:`VIEW_M` from it, looking at it within :data:`VIEW_CONE_DEG` of the wall's normal,
    clear of the wall and unoccluded; of those, the heading nearest straight down (where the arm
    holds heading best)."""
    from sim.anatomy import default_stomach_sdf
    from sim.camera.optics import CameraPose
    from sim.frames import capsule_frame
    from sim.scenario.exam.views import sphere_directions
    from sim.training.markers import VIEW_CLEARANCE_M, sighted

    dirs = sphere_directions(400)
    dirs = dirs[dirs @ -marker.normal >= math.cos(math.radians(VIEW_CONE_DEG))]
    dirs = dirs[np.argsort(-(dirs @ DOWN))]
    lens = marker.position_m - VIEW_M * dirs
    centres = lens - drill.lens_offset_m * dirs
    clear = default_stomach_sdf().distance_m(centres) <= -VIEW_CLEARANCE_M
    for d, c, o in zip(dirs[clear], centres[clear], lens[clear], strict=True):
        if sighted(drill.scene, marker, CameraPose(o, capsule_frame(d))):
            return c, d
    return marker.position_m + (VIEW_M + drill.lens_offset_m) * marker.normal, -marker.normal


def run_reference(name: DrillName | str, seed: int) -> Scores:
    """The expert's attempt at drill ``name`` of ``seed`` (module docstring)."""
    spec = drill_spec(name)
    if spec.name is DrillName.LANDMARKS:
        return _landmarks(seed)
    sim = _simulation(spec.scene, seed)
    drill = make_drill(spec.name, seed, sim.params, sim.target_position_m.copy())
    scorer = AttemptScorer()
    views: dict[int, list[tuple[np.ndarray, np.ndarray | None]]] = {}
    while True:
        progress = observe(sim, drill, scorer)
        if progress.done:
            return scorer.scores(progress)
        if spec.name is DrillName.COMPASS:
            _twist_toward(sim, progress.target_position_m)
        else:
            if progress.found not in views:  # by the home point, the lumen's roomiest
                route = [
                    (sim.setup.home_m, None),
                    marker_view(drill, drill.markers[progress.found]),
                ]
                views[progress.found] = route
            route = views[progress.found]
            if len(route) > 1 and np.linalg.norm(sim.target_position_m - route[0][0]) < HUB_M:
                route.pop(0)
            _twist_toward(sim, *route[0])
        sim.step_control()


def _landmarks(seed: int) -> Scores:
    from sim.experiments.runner import RunSettings
    from sim.scenario.exam.phase import ExamPhase
    from sim.scenario.exam.scenes import exam_planner, exam_simulation
    from sim.scenario.exam.session import ExamSession
    from sim.scenario.exam.views import ViewComputer
    from sim.training.drills import LandmarksDrill

    sim, lumen = exam_simulation(0, RunSettings(seed=seed))
    planner = exam_planner(0, sim, lumen)
    start = sim.gate_target(planner.home_m, np.array([0.0, 0.0, -1.0]))
    if not start.accepted:
        raise RuntimeError(f"the exam's start pose is refused by the gate: {start.reason}")
    for _ in range(round(SETTLE_S / sim.config.controller.period_s)):
        sim.step_control()
    drill = LandmarksDrill(seed, ViewComputer(planner.lumen))
    session = ExamSession(planner)
    session.start()
    scorer = AttemptScorer()
    while True:
        progress = observe(sim, drill, scorer)
        if progress.done:
            return scorer.scores(progress)
        if session.phase is ExamPhase.REPLAN:
            session.replan(sim)
        if session.phase is ExamPhase.DONE:  # nothing more to plan: hold until the limit
            sim.stop_preset()
        sim.step_control()
        session.tick(sim)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.experiments drills")
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 (1)")
    parser.add_argument(
        "--drill", action="append", choices=[d.value for d in DrillName], help="(all)"
    )
    args = parser.parse_args(argv)
    if not 1 <= args.seeds <= 100:
        parser.error(f"--seeds must be in [1, 100], got {args.seeds}")
    metrics: dict = {}
    for name in args.drill or [d.value for d in DrillName]:
        runs = []
        for seed in range(args.seeds):
            wall = time.perf_counter()
            scores = run_reference(name, seed)
            runs.append({"seed": seed, "wall_s": time.perf_counter() - wall, **scores.to_dict()})
            print(f"{name} seed {seed}: {'passed' if scores.passed else 'failed'} "
                  f"{scores.found}/{scores.total} in {scores.time_s:.1f} s, "
                  f"score {scores.score:.1f}")  # fmt: skip
        metrics[name] = runs
        first = runs[0]
        metrics[f"drill_reference_{name}_s"] = first["time_s"] if first["passed"] else None
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return 0
