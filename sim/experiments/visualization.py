"""``python -m sim.experiments visualization --out DIR``: the paper's claim, measured.

The paper gives up the capsule's heading near the arm's singularities to keep force control, and
argues that a capsule camera's wide field of view (156°) still sees the mucosa. This experiment
measures it inside the stomach phantom (:mod:`sim.anatomy`, the camera of :mod:`sim.camera`).

Runs (closed loop, headless, the capsule inside the stomach's walls, the paper's singular
settings for its maneuvers: r = 60°/s, exact heading cost):

- the paper's singular maneuvers: ``singular-levitate`` (w3 = 20), ``singular-transition``,
  ``singular-ushape``, around the tank centre, which is the phantom's home point (mid-body);
- ``tour``: a manual-style look-around: from the home point toward each landmark in the exam's
  order (cardia, fundus, body, angulus, antrum, pylorus), the heading aimed at it, held, back.

"With" and "without" the heading given up. For every sampled tick, the faces seen
(:func:`sim.camera.visibility.visible_faces`, exact occlusion, 50 mm, 75°) are computed twice from
the same true capsule position: **with** the true orientation (what the controller achieved, the
heading given up where it had to be), and **without**, the orientation turned by the shortest
rotation onto the commanded heading (what an operator asked the camera to look at; roll kept).
Coverage accumulates over each run for both.

Reported (``metrics.json``; fractions are area-weighted, of the whole mucosa or of a landmark):

- per run: ``coverage_total_actual`` / ``coverage_total_commanded``; ``coverage_lost`` = the
  area the commanded views saw and the actual views never did, over the mucosa;
  ``landmarks_actual`` / ``landmarks_commanded``; ``sacrificed_fraction`` (ticks with the heading
  given up); ``heading_error_deg_p50_sacrificed``; ``view_kept_p50_sacrificed``: per sacrificed
  tick, the share (by area) of what the commanded view sees that the actual view also sees, the
  median; the same with a 90° field of view (``view_kept_p50_sacrificed_fov90``), to show what the
  wide field buys;
- top level: the same worst case over runs and a one-line ``finding``.

Sampling: one pose in :data:`SAMPLE_EVERY` control ticks (25 Hz ticks → 5 Hz poses).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from sim.anatomy import default_stomach
from sim.camera import (
    CapsuleCameraRenderer,
    Coverage,
    MucosaScene,
    ViewingLimits,
    camera_pose,
    visible_faces,
)
from sim.camera.scenes import stomach_mesh
from sim.experiments.runner import RunSettings, simulation_for
from sim.frames import quaternion_from_matrix, rotation_from_vector, rotation_from_wxyz
from sim.scenario.maneuvers import ManeuverName
from sim.scenario.presets import make_maneuver
from sim.scene import Scene

SAMPLE_EVERY = 5
#: The paper's singular settings (sim.experiments.suite): r = 60°/s, exact heading cost.
SINGULAR_R_RAD_S = math.radians(60.0)
SINGULAR_HEADING_DAMPING = 0.0
SINGULAR_RUNS = (
    ManeuverName.SINGULAR_LEVITATE,
    ManeuverName.SINGULAR_TRANSITION,
    ManeuverName.SINGULAR_USHAPE,
)
#: The tour: how far toward each landmark the capsule moves (fraction of the way), hold [s].
TOUR_REACH = 0.4
TOUR_MOVE_S = 6.0
TOUR_HOLD_S = 4.0
NARROW_FOV_DEG = 90.0


@dataclass
class PoseLog:
    """Sampled poses of one run: true position, true orientation, commanded heading."""

    t_s: list[float] = field(default_factory=list)
    position_m: list[np.ndarray] = field(default_factory=list)
    orientation_wxyz: list[np.ndarray] = field(default_factory=list)
    heading_cmd: list[np.ndarray] = field(default_factory=list)
    sacrificed: list[bool] = field(default_factory=list)


def commanded_orientation(orientation_wxyz: np.ndarray, heading_cmd: np.ndarray) -> np.ndarray:
    """The orientation turned by the shortest rotation that takes its heading onto
    ``heading_cmd`` (roll about the heading kept)."""
    rot = rotation_from_wxyz(orientation_wxyz)
    h = rot[:, 2]
    c = np.asarray(heading_cmd, dtype=float)
    c = c / np.linalg.norm(c)
    axis = np.cross(h, c)
    s, cos = float(np.linalg.norm(axis)), float(np.clip(h @ c, -1.0, 1.0))
    if s < 1e-12:
        turn = np.eye(3) if cos > 0 else rotation_from_vector(math.pi * rot[:, 0])
    else:
        turn = rotation_from_vector(axis / s * math.atan2(s, cos))
    return quaternion_from_matrix(turn @ rot)


def _sample(sim, log: PoseLog, heading_cmd: np.ndarray) -> None:
    snap = sim.snapshot()
    log.t_s.append(snap.t_s)
    log.position_m.append(snap.capsule_position_m.copy())
    log.orientation_wxyz.append(snap.capsule_orientation_wxyz.copy())
    log.heading_cmd.append(np.asarray(heading_cmd, dtype=float).copy())
    log.sacrificed.append(bool(snap.heading_sacrificed))


def run_singular(name: ManeuverName, settings: RunSettings) -> PoseLog:
    """One of the paper's singular maneuvers (w3 = 20 for the levitation)."""
    sim = simulation_for(settings)
    kw = {"w3": 20.0} if name is ManeuverName.SINGULAR_LEVITATE else {}
    maneuver = make_maneuver(name, sim.arm, sim.params, **kw)
    first = maneuver.reference(0.0)
    if maneuver.weights is not None:
        sim.controller.reconfigure(weights=maneuver.weights)
    sim.target_position_m, sim.target_heading = first.position_m, first.heading
    period = sim.config.controller.period_s
    for _ in range(round(settings.settle_s / period)):
        sim.step_control()
    sim.start_preset(maneuver)
    log = PoseLog()
    t0 = sim.t_s
    for k in range(round((maneuver.duration_s + settings.tail_s) / period)):
        sim.step_control()
        if k % SAMPLE_EVERY == 0:
            _sample(sim, log, maneuver.reference(sim.t_s - t0).heading)
    return log


def tour_waypoints(home_m: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(position [m], heading) of each stop: toward each landmark's centroid, aimed at it."""
    stomach = default_stomach()
    mesh = stomach.trimesh()
    centres, areas = mesh.triangles_center, mesh.area_faces
    stops = []
    for k in range(6):
        faces = stomach.face_landmarks == k
        centroid = (centres[faces] * areas[faces, None]).sum(0) / areas[faces].sum()
        d = centroid - home_m
        stops.append((home_m + TOUR_REACH * d, d / np.linalg.norm(d)))
    return stops


def run_tour(settings: RunSettings) -> PoseLog:
    """The manual-style look-around (module docstring)."""
    sim = simulation_for(settings)
    home = np.asarray(sim.params.scene.tank_center_m, dtype=float)
    down = np.array([0.0, 0.0, -1.0])
    sim.target_position_m, sim.target_heading = home, down
    period = sim.config.controller.period_s
    for _ in range(round(settings.settle_s / period)):
        sim.step_control()
    log = PoseLog()
    k = 0
    legs = []
    for pos, heading in tour_waypoints(home):
        legs += [(pos, heading), (home, down)]
    p_prev, h_prev = home, down
    for pos, heading in legs:
        n_move, n_hold = round(TOUR_MOVE_S / period), round(TOUR_HOLD_S / period)
        for i in range(n_move + n_hold):
            s = min(1.0, (i + 1) / n_move)
            h = _slerp(h_prev, heading, s)
            sim.target_position_m = p_prev + s * (pos - p_prev)
            sim.target_heading = h
            sim.step_control()
            if k % SAMPLE_EVERY == 0:
                _sample(sim, log, h)
            k += 1
        p_prev, h_prev = pos, heading
    return log


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    cos = float(np.clip(a @ b, -1.0, 1.0))
    theta = math.acos(cos)
    if theta < 1e-9:
        return b.copy()
    out = (math.sin((1 - s) * theta) * a + math.sin(s * theta) * b) / math.sin(theta)
    return out / np.linalg.norm(out)


def _views(scene: MucosaScene, log: PoseLog, lens_m: float, limits: ViewingLimits):
    actual, commanded = [], []
    for p, q, hc in zip(log.position_m, log.orientation_wxyz, log.heading_cmd, strict=True):
        actual.append(visible_faces(scene, camera_pose(p, q, lens_m), limits))
        qc = commanded_orientation(q, hc)
        commanded.append(visible_faces(scene, camera_pose(p, qc, lens_m), limits))
    return actual, commanded


def evaluate(scene: MucosaScene, log: PoseLog, lens_m: float) -> dict:
    """The run's metrics (module docstring)."""
    areas = scene.face_areas_m2
    total_area = float(areas.sum())
    out: dict = {"samples": len(log.t_s)}
    for fov_key, limits in (
        ("", ViewingLimits()),
        ("_fov90", ViewingLimits(fov_deg=NARROW_FOV_DEG)),
    ):
        actual, commanded = _views(scene, log, lens_m, limits)
        cov_a, cov_c = Coverage(scene), Coverage(scene)
        kept = []
        for a, c, sacrificed in zip(actual, commanded, log.sacrificed, strict=True):
            cov_a.add(a)
            cov_c.add(c)
            if sacrificed and len(c):
                kept.append(float(areas[np.intersect1d(a, c)].sum() / areas[c].sum()))
        lost = cov_c.seen & ~cov_a.seen
        out[f"view_kept_p50_sacrificed{fov_key}"] = float(np.median(kept)) if kept else None
        out[f"coverage_total_actual{fov_key}"] = cov_a.total
        out[f"coverage_total_commanded{fov_key}"] = cov_c.total
        out[f"coverage_lost{fov_key}"] = float(areas[lost].sum() / total_area)
        if not fov_key:
            out["landmarks_actual"] = cov_a.landmarks()
            out["landmarks_commanded"] = cov_c.landmarks()
            out["view_kept_series"] = kept
    h_true = np.array([rotation_from_wxyz(q)[:, 2] for q in log.orientation_wxyz])
    h_cmd = np.array(log.heading_cmd)
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", h_true, h_cmd), -1, 1)))
    sac = np.asarray(log.sacrificed)
    out["sacrificed_fraction"] = float(sac.mean()) if len(sac) else 0.0
    out["heading_error_deg_p50"] = float(np.median(err))
    out["heading_error_deg_p50_sacrificed"] = float(np.median(err[sac])) if sac.any() else None
    out["heading_error_deg_max"] = float(err.max())
    inside = scene.mesh.contains(np.array(log.position_m))
    out["inside_stomach_fraction"] = float(inside.mean())
    return out


def worst_views(scene: MucosaScene, log: PoseLog, lens_m: float) -> tuple[np.ndarray, ...]:
    """Images (actual, commanded) at the tick of the largest heading error."""
    h_true = np.array([rotation_from_wxyz(q)[:, 2] for q in log.orientation_wxyz])
    err = np.einsum("ij,ij->i", h_true, np.array(log.heading_cmd))
    k = int(np.argmin(err))
    renderer = CapsuleCameraRenderer(scene)
    q = log.orientation_wxyz[k]
    a = renderer.render(camera_pose(log.position_m[k], q, lens_m)).image
    qc = commanded_orientation(q, log.heading_cmd[k])
    c = renderer.render(camera_pose(log.position_m[k], qc, lens_m)).image
    return a, c, float(math.degrees(math.acos(np.clip(err[k], -1, 1))))


def plot(results: dict, images: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    fig = plt.figure(figsize=(13, 8))
    ax = fig.add_subplot(2, 2, 1)
    x = np.arange(len(names))
    ax.bar(x - 0.2, [100 * results[n]["coverage_total_commanded"] for n in names], 0.4,
           label="commanded heading")  # fmt: skip
    ax.bar(x + 0.2, [100 * results[n]["coverage_total_actual"] for n in names], 0.4,
           label="actual (heading given up where needed)")  # fmt: skip
    ax.set_xticks(x, names, rotation=15)
    ax.set_ylabel("mucosa seen [%]")
    ax.set_title("coverage over each run (156°, 50 mm, 75°)")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 2, 2)
    for n in names:
        series = results[n]["view_kept_series"]
        if series:
            ax.plot(100 * np.asarray(series), label=n)
    ax.set_ylabel("commanded view also seen [%]")
    ax.set_xlabel("sampled tick with heading given up")
    ax.set_ylim(0, 105)
    ax.set_title("what the camera still sees while heading is given up")
    ax.legend(fontsize=8)
    for i, (title, img) in enumerate(images.items()):
        ax = fig.add_subplot(2, 4, 5 + i)
        ax.imshow(img)
        ax.set_title(title, fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "visualization.png", dpi=110)
    plt.close(fig)


def run(out: Path, settings: RunSettings) -> dict:
    """Every run, metrics and the plot; returns the metrics (also written to ``metrics.json``)."""
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    geometry = stomach_mesh()
    scene = MucosaScene(geometry.mesh, geometry.face_landmarks, geometry.landmarks)
    singular = replace(settings, r_rad_s=SINGULAR_R_RAD_S, heading_damping=SINGULAR_HEADING_DAMPING)
    logs = {str(name): run_singular(name, singular) for name in SINGULAR_RUNS}
    logs["tour"] = run_tour(settings)
    lens = 0.5 * simulation_for(settings).params.capsule.length_m
    results = {name: evaluate(scene, log, lens) for name, log in logs.items()}
    images = {}
    for name in ("singular-transition", "tour"):
        a, c, err = worst_views(scene, logs[name], lens)
        images[f"{name}: commanded"] = c
        images[f"{name}: actual ({err:.0f}° off)"] = a
    plot(results, images, out)
    kept = [
        r["view_kept_p50_sacrificed"] for r in results.values() if r["view_kept_p50_sacrificed"]
    ]
    kept90 = [
        r["view_kept_p50_sacrificed_fov90"]
        for r in results.values()
        if r["view_kept_p50_sacrificed_fov90"]
    ]
    lost = max(r["coverage_lost"] for r in results.values())
    metrics = {
        "experiment": "visualization",
        "runs": {
            n: {k: v for k, v in r.items() if k != "view_kept_series"} for n, r in results.items()
        },
        "coverage_lost_max": lost,
        "view_kept_p50_sacrificed_min": min(kept) if kept else None,
        "view_kept_p50_sacrificed_fov90_min": min(kept90) if kept90 else None,
        "limits": {
            "working_distance_m": ViewingLimits().working_distance_m,
            "max_incidence_deg": ViewingLimits().max_incidence_deg,
            "fov_deg": ViewingLimits().fov_deg,
        },  # fmt: skip
        "sample_every_ticks": SAMPLE_EVERY,
        "wall_seconds": time.perf_counter() - start,
    }
    metrics["finding"] = _finding(metrics)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


def _finding(m: dict) -> str:
    kept = m["view_kept_p50_sacrificed_min"]
    kept90 = m["view_kept_p50_sacrificed_fov90_min"]
    if kept is None:
        return "heading was never given up in these runs"
    return (
        f"while heading is given up, the 156° camera still sees at least {100 * kept:.0f} % "
        f"(median per run, worst run) of what the commanded heading would show "
        f"({'' if kept90 is None else f'{100 * kept90:.0f} % with a 90° lens'}); coverage lost "
        f"over a run at most {100 * m['coverage_lost_max']:.1f} % of the mucosa"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.experiments visualization")
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--localization-hz", type=float, default=90.0)
    parser.add_argument("--settle-s", type=float, default=10.0)
    args = parser.parse_args(argv)
    settings = RunSettings(
        localization_hz=args.localization_hz,
        seed=args.seed,
        settle_s=args.settle_s,
        scene=Scene.STOMACH,
    )
    metrics = run(args.out, settings)
    print(json.dumps({k: v for k, v in metrics.items() if k != "runs"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
