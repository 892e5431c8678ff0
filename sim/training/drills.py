"""The training drills, defined here once: their names, scenes, limits and rules.

The drills of a published magnet-assisted capsule endoscopy training programme (Endoscopy
International Open, doi 10.1055/s-0044-1783659) and the clinical six-landmark exam:

- ``compass`` (tank): four targets :data:`COMPASS_RADIUS_M` north (+y), east (+x), south and
  west of the start, shown one at a time in a seeded order; a target is reached when the
  capsule's centre stays within :data:`COMPASS_TOLERANCE_M` of it for :data:`COMPASS_DWELL_S`;
  limit 60 s.
- ``numbers`` (stomach): eight numbered markers on the mucosa (:mod:`sim.training.markers`),
  found in order when seen (20° of the optical axis, 40 mm, unoccluded) for
  :data:`NUMBERS_DWELL_S`; limit 4 min.
- ``landmarks`` (stomach): the six landmarks, each ≥ 90 % seen by the camera's coverage rule
  (:mod:`sim.camera.coverage`); limit 10 min.

A drill is a pure function of the capsule's true pose over time: :meth:`Drill.update` takes the
simulation time and the pose and returns the :class:`DrillProgress`. The clock starts at the
first update; the drill is done when every target is found (passed) or the limit is reached
(failed). The backend, the experiments and the tests all feed it the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from sim.errors import InvalidInputError, OutOfRangeError
from sim.scene import Scene

if TYPE_CHECKING:  # the wire's module imports the names: they load no geometry
    from sim.training.markers import Marker

#: Distance of the compass targets from the start [m].
COMPASS_RADIUS_M = 0.075
#: A compass target is reached within this distance [m] ...
COMPASS_TOLERANCE_M = 0.005
#: ... held this long [s].
COMPASS_DWELL_S = 1.0
#: A marker must stay sighted this long to be found [s].
NUMBERS_DWELL_S = 0.5
#: Coverage updates per simulated second in the landmarks drill (the exam's rate).
COVERAGE_HZ = 12.5
#: Compass directions in the world frame: north = +y, east = +x.
COMPASS_POINTS = {"N": (0.0, 1.0, 0.0), "E": (1.0, 0.0, 0.0), "S": (0.0, -1.0, 0.0),
                  "W": (-1.0, 0.0, 0.0)}  # fmt: skip
#: Samples within this much of a dwell's end count it as complete (float steps) [s].
_TIME_EPS_S = 1e-6


class DrillName(StrEnum):
    """The drills (``python -m server --drill NAME``, ``magcap/state``'s ``drill.name``)."""

    COMPASS = "compass"
    """Four compass targets 75 mm from the start in the tank, one at a time; 60 s."""
    NUMBERS = "numbers"
    """Eight numbered markers on the stomach's mucosa, found in order; 4 min."""
    LANDMARKS = "landmarks"
    """The six-landmark exam, each landmark ≥ 90 % seen; 10 min."""


@dataclass(frozen=True)
class DrillSpec:
    """What a drill is (the module docstring's table).

    Attributes:
        name: The drill.
        scene: Where it runs.
        limit_s: Time allowed [s] (simulated).
        total: Targets to find.
    """

    name: DrillName
    scene: Scene
    limit_s: float
    total: int


SPECS: dict[DrillName, DrillSpec] = {
    DrillName.COMPASS: DrillSpec(DrillName.COMPASS, Scene.TANK, 60.0, 4),
    DrillName.NUMBERS: DrillSpec(DrillName.NUMBERS, Scene.STOMACH, 240.0, 8),
    DrillName.LANDMARKS: DrillSpec(DrillName.LANDMARKS, Scene.STOMACH, 600.0, 6),
}


def drill_spec(name: DrillName | str) -> DrillSpec:
    """The spec of ``name``; raises :class:`InvalidInputError` for an unknown drill."""
    try:
        return SPECS[DrillName(name)]
    except ValueError:
        raise InvalidInputError("drill", name, f"one of {[d.value for d in DrillName]}") from None


@dataclass(frozen=True)
class DrillProgress:
    """Where a drill is (SI units, world frame).

    Attributes:
        name, seed: The drill and its seed.
        elapsed_s: Simulated time since the drill started [s] (frozen once done).
        limit_s: Its limit [s].
        found: Targets found so far; ``total``: to find.
        target_position_m: Where the current target is [m] (the compass target, the next
            marker, the first incomplete landmark's centroid); None once done.
        done: Every target found, or the limit reached.
        passed: None while running; then whether every target was found within the limit.
        found_at_s: Elapsed time at which each target was found [s], in order.
        coverage: The landmarks drill's seen fractions (``total`` and each landmark), else None.
        target_label: What the current target is called (the compass point ``N``/``E``/``S``/
            ``W``, the number, the landmark); None once done.
        target_normal: The numbers drill's wall normal at the current marker, into the lumen;
            None for the other drills and once done.
    """

    name: DrillName
    seed: int
    elapsed_s: float
    limit_s: float
    found: int
    total: int
    target_position_m: np.ndarray | None
    done: bool
    passed: bool | None
    found_at_s: tuple[float, ...] = ()
    coverage: dict[str, float] | None = None
    target_label: str | None = None
    target_normal: np.ndarray | None = None


@dataclass
class _Clock:
    """The drill's clock and its found times."""

    t0_s: float | None = None
    elapsed_s: float = 0.0
    found_at_s: list[float] = field(default_factory=list)
    done: bool = False
    passed: bool | None = None


class Drill:
    """One attempt at a drill (module docstring). Subclasses say what the targets are and
    when the current one is found (:meth:`_observe`)."""

    def __init__(self, spec: DrillSpec, seed: int) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise InvalidInputError("seed", seed, "an integer")
        self.spec = spec
        self.seed = int(seed)
        self._clock = _Clock()

    @property
    def found(self) -> int:
        return len(self._clock.found_at_s)

    def update(
        self, t_s: float, position_m: np.ndarray, orientation_wxyz: np.ndarray
    ) -> DrillProgress:
        """Advance to simulated time ``t_s`` [s] with the capsule's true pose (its centre [m],
        its orientation wxyz); the progress. Samples before the latest are refused."""
        c = self._clock
        if not math.isfinite(t_s):
            raise InvalidInputError("t_s", t_s, "a finite time [s]")
        if c.done:
            return self.progress()
        if c.t0_s is None:
            c.t0_s = float(t_s)
        elapsed = float(t_s) - c.t0_s
        if elapsed < c.elapsed_s - _TIME_EPS_S:
            raise OutOfRangeError("t_s", t_s, f">= the latest sample's {c.t0_s + c.elapsed_s} s")
        c.elapsed_s = elapsed
        if self._observe(elapsed, np.asarray(position_m, float), np.asarray(orientation_wxyz)):
            c.found_at_s.append(elapsed)
        if self.found >= self.spec.total:
            c.done, c.passed = True, elapsed <= self.spec.limit_s + _TIME_EPS_S
        elif elapsed >= self.spec.limit_s - _TIME_EPS_S:
            c.done, c.passed = True, False
        return self.progress()

    def progress(self) -> DrillProgress:
        c = self._clock
        return DrillProgress(
            name=self.spec.name,
            seed=self.seed,
            elapsed_s=c.elapsed_s,
            limit_s=self.spec.limit_s,
            found=self.found,
            total=self.spec.total,
            target_position_m=None if c.done else self.target_position_m(),
            done=c.done,
            passed=c.passed,
            found_at_s=tuple(c.found_at_s),
            coverage=self._coverage(),
            target_label=None if c.done else self.target_label(),
            target_normal=None if c.done else self.target_normal(),
        )

    # -- what subclasses define ----------------------------------------------------------------

    def target_position_m(self) -> np.ndarray | None:
        """Where the current target is [m]."""
        raise NotImplementedError

    def target_label(self) -> str | None:
        """What the current target is called."""
        raise NotImplementedError

    def target_normal(self) -> np.ndarray | None:
        """The wall's normal at the current target, when it lies on the wall."""
        return None

    def _observe(self, elapsed_s: float, position_m: np.ndarray, orientation: np.ndarray) -> bool:
        """Whether the current target is found at this sample."""
        raise NotImplementedError

    def _coverage(self) -> dict[str, float] | None:
        return None


class _Dwell:
    """A condition that must hold without a break for ``dwell_s``."""

    def __init__(self, dwell_s: float) -> None:
        self.dwell_s = dwell_s
        self.since_s: float | None = None

    def holds(self, elapsed_s: float, condition: bool) -> bool:
        if not condition:
            self.since_s = None
            return False
        if self.since_s is None:
            self.since_s = elapsed_s
        if elapsed_s - self.since_s >= self.dwell_s - _TIME_EPS_S:
            self.since_s = None
            return True
        return False


class CompassDrill(Drill):
    """``compass``: four targets around ``start_m`` [m], in the seed's order."""

    def __init__(self, seed: int, start_m: np.ndarray) -> None:
        super().__init__(SPECS[DrillName.COMPASS], seed)
        start = np.asarray(start_m, dtype=float)
        if start.shape != (3,) or not np.isfinite(start).all():
            raise InvalidInputError("start_m", start_m, "a finite 3-vector [m]")
        order = np.random.default_rng(self.seed).permutation(len(COMPASS_POINTS))
        names = list(COMPASS_POINTS)
        self.order: tuple[str, ...] = tuple(names[i] for i in order)
        self.targets_m = np.array(
            [start + COMPASS_RADIUS_M * np.asarray(COMPASS_POINTS[n]) for n in self.order]
        )
        self._dwell = _Dwell(COMPASS_DWELL_S)

    def target_position_m(self) -> np.ndarray | None:
        return self.targets_m[self.found].copy() if self.found < len(self.targets_m) else None

    def target_label(self) -> str | None:
        return self.order[self.found] if self.found < len(self.order) else None

    def _observe(self, elapsed_s: float, position_m: np.ndarray, orientation: np.ndarray) -> bool:
        near = float(np.linalg.norm(position_m - self.targets_m[self.found])) <= COMPASS_TOLERANCE_M
        return self._dwell.holds(elapsed_s, near)


class NumbersDrill(Drill):
    """``numbers``: ``markers`` on ``scene`` (a :class:`sim.camera.MucosaScene`), in their
    order; the lens ``lens_offset_m`` [m] ahead of the capsule's centre."""

    def __init__(self, seed: int, scene, markers: tuple[Marker, ...], lens_offset_m: float) -> None:
        spec = SPECS[DrillName.NUMBERS]
        if len(markers) == 0:
            raise InvalidInputError("markers", markers, "at least one marker")
        super().__init__(DrillSpec(spec.name, spec.scene, spec.limit_s, len(markers)), seed)
        self.scene = scene
        self.markers = tuple(markers)
        self.lens_offset_m = float(lens_offset_m)
        self._dwell = _Dwell(NUMBERS_DWELL_S)
        from sim.camera.optics import camera_pose
        from sim.training.markers import sighted

        self._pose, self._sighted = camera_pose, sighted

    def target_position_m(self) -> np.ndarray | None:
        n = self.found
        return self.markers[n].position_m.copy() if n < len(self.markers) else None

    def target_label(self) -> str | None:
        n = self.found
        return str(self.markers[n].number) if n < len(self.markers) else None

    def target_normal(self) -> np.ndarray | None:
        n = self.found
        return self.markers[n].normal.copy() if n < len(self.markers) else None

    def _observe(self, elapsed_s: float, position_m: np.ndarray, orientation: np.ndarray) -> bool:
        pose = self._pose(position_m, orientation, self.lens_offset_m)
        seen = self._sighted(self.scene, self.markers[self.found], pose)
        return self._dwell.holds(elapsed_s, seen)


class LandmarksDrill(Drill):
    """``landmarks``: coverage by ``viewer`` (a :class:`sim.scenario.exam.views.ViewComputer`,
    the camera's rule) at :data:`COVERAGE_HZ`; found = landmarks ≥ 90 % seen."""

    def __init__(self, seed: int, viewer) -> None:
        from sim.camera.coverage import LANDMARK_COMPLETE_FRACTION, Coverage

        super().__init__(SPECS[DrillName.LANDMARKS], seed)
        self._complete_fraction = LANDMARK_COMPLETE_FRACTION
        self.viewer = viewer
        self.coverage = Coverage(viewer.lumen.scene)
        self._next_s = -math.inf
        self._complete: list[str] = []
        scene = viewer.lumen.scene
        self._centroids = {}
        for k, name in enumerate(scene.landmarks):
            faces = scene.face_landmarks == k
            w = scene.face_areas_m2[faces]
            self._centroids[name] = (scene.face_centroids_m[faces] * w[:, None]).sum(0) / w.sum()

    def target_position_m(self) -> np.ndarray | None:
        name = self.target_label()
        return None if name is None else self._centroids[name].copy()

    def target_label(self) -> str | None:
        """The first landmark not yet complete."""
        return next((n for n in self._centroids if n not in self._complete), None)

    def _observe(self, elapsed_s: float, position_m: np.ndarray, orientation: np.ndarray) -> bool:
        if elapsed_s + _TIME_EPS_S >= self._next_s:
            self._next_s = elapsed_s + 1.0 / COVERAGE_HZ
            self.coverage.add(self.viewer.seen_by_capsule(position_m, orientation))
        # One landmark per sample at most: each gets its own found time.
        for name, fraction in self.coverage.landmarks().items():
            if name not in self._complete and fraction >= self._complete_fraction:
                self._complete.append(name)
                return True
        return False

    def _coverage(self) -> dict[str, float]:
        return {"total": self.coverage.total, **self.coverage.landmarks()}


def make_drill(name: DrillName | str, seed: int, params, start_m: np.ndarray) -> Drill:
    """The drill ``name`` of ``seed`` in its scene (the shipped phantom for the stomach's),
    starting from ``start_m`` [m] (the capsule's hover when the drill starts).

    Raises:
        InvalidInputError: an unknown drill or a bad seed.
    """
    spec = drill_spec(name)
    if spec.name is DrillName.COMPASS:
        return CompassDrill(seed, start_m)
    from sim.anatomy import default_stomach, default_stomach_sdf
    from sim.scenario.exam.scenes import lumen_of

    lumen = lumen_of(default_stomach(), default_stomach_sdf(), params)
    if spec.name is DrillName.NUMBERS:
        from sim.training.markers import place_markers

        offset = lumen.capsule.lens_offset_m
        markers = place_markers(lumen.scene, lumen.signed_distance_m, offset, seed)
        return NumbersDrill(seed, lumen.scene, markers, offset)
    from sim.scenario.exam.views import ViewComputer

    return LandmarksDrill(seed, ViewComputer(lumen))
