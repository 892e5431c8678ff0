"""The stomach phantom's shape: a J-shaped centreline with a radius profile, and its variants.

Local frame of the stomach (metres): x to the patient's left, y superior (towards the head),
z anterior (for a patient lying supine this is world z up, see :mod:`sim.anatomy.placement`).
The lumen is the union of spheres swept along the centreline (radius ``r(u)``, ``u`` the
normalized arc length from the fundus' centre, 0, to the pylorus, 1): the fundus' dome is the
first sphere, the body descends along the patient's left, the greater curvature turns at the
bottom of the J and the antrum rises to the right towards the pylorus. In a supine patient the
fundus is posterior (it holds the water) and the antrum anterior, hence the centreline's z.
Two closed stubs join the lumen: the oesophagus at the cardia and the duodenum past the pylorus,
both narrower than the capsule (the capsule stays in the stomach, as with a closed sphincter).

Proportions follow a water-distended adult stomach of ≈ 1 L (0.8–1.5 L) with a greater
curvature of ≈ 250–300 mm, measured along the convex margin (:mod:`sim.anatomy.stats`): a short,
wide J, body diameter ≈ 85–90 mm in the coronal plane (deeper anteroposteriorly), antrum
narrowing to a pyloric canal of ≈ 10 mm. A longer, slimmer J of the same volume has a greater
curvature of 320–350 mm. The fundus lies ≈ 20 mm posterior of the bottom of the J (after the
stretch), the antrum rises anteriorly. :meth:`StomachShape.variant` draws the shape parameters
from a seed within those proportions (seed 0: the nominal shape; every seed 0–30 measured within
both ranges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from sim.errors import OutOfRangeError

#: Spacing of the swept spheres along the centreline [m] (scallops of Δ²/8r, far below 1 µm).
SPHERE_SPACING_M = 0.6e-3


@dataclass(frozen=True)
class StomachShape:
    """Shape parameters of the phantom (lengths in metres before ``scale``).

    Attributes:
        scale: Uniform scale of every length (volume goes with its cube).
        j_curvature: 0 = the antrum runs nearly horizontally to the pylorus (a "steer-horn"
            stomach), 1 = it rises steeply (a deep J).
        body_length_m: Height of the fundus' centre above the bottom of the J.
        antrum_length_m: Centreline length from the bottom of the J to the pylorus.
        fundus_radius_m: Radius of the fundus' dome.
        body_radius_m: Radius of the body's lumen.
        antrum_radius_m: Radius where the antrum begins (it narrows to the pylorus).
        depth_ratio: Anteroposterior stretch (local z) of the lumen: a water-filled
            stomach in a supine patient is deeper than its coronal outline suggests (the fundus
            holds water posteriorly, the antrum lies anteriorly). Volume goes with it.
        rugae_depth_m: Height of the mucosal folds (distended: a few millimetres).
        rugae_count: Folds around the circumference of the body.
        seed: Seed of the folds' meander (their phases).
    """

    scale: float = 0.835
    j_curvature: float = 0.1
    body_length_m: float = 0.068
    antrum_length_m: float = 0.040
    fundus_radius_m: float = 0.039
    body_radius_m: float = 0.053
    antrum_radius_m: float = 0.030
    depth_ratio: float = 1.6
    rugae_depth_m: float = 0.0032
    rugae_count: int = 18
    seed: int = 0

    #: Valid ranges of the parameters (checked by :meth:`checked`).
    RANGES = {
        "scale": (0.7, 1.3),
        "j_curvature": (0.0, 1.0),
        "body_length_m": (0.05, 0.15),
        "antrum_length_m": (0.035, 0.10),
        "fundus_radius_m": (0.034, 0.060),
        "body_radius_m": (0.030, 0.062),
        "antrum_radius_m": (0.022, 0.042),
        "depth_ratio": (1.0, 1.8),
        "rugae_depth_m": (0.0, 0.006),
        "rugae_count": (8, 30),
    }
    #: Ranges the seeded variants are drawn from (a subset of RANGES, keeping 0.8–1.5 L).
    VARIANT_RANGES = {
        "scale": (0.83, 0.855),
        "j_curvature": (0.0, 0.3),
        "body_length_m": (0.064, 0.072),
        "antrum_length_m": (0.038, 0.043),
        "fundus_radius_m": (0.036, 0.041),
        "body_radius_m": (0.051, 0.054),
        "antrum_radius_m": (0.028, 0.032),
        "depth_ratio": (1.52, 1.68),
        "rugae_depth_m": (0.0025, 0.0040),
        "rugae_count": (15, 21),
    }

    def checked(self) -> StomachShape:
        """``self`` if every parameter is within :attr:`RANGES`, else :class:`OutOfRangeError`."""
        for name, (lo, hi) in self.RANGES.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
                raise OutOfRangeError(name, value, f"a number in [{lo}, {hi}]")
        if self.antrum_radius_m > self.body_radius_m:
            raise OutOfRangeError(
                "antrum_radius_m", self.antrum_radius_m, f"≤ body_radius_m ({self.body_radius_m})"
            )
        return self

    @classmethod
    def variant(cls, seed: int, **overrides: float) -> StomachShape:
        """Seed 0: the nominal shape; other seeds draw each parameter in :attr:`VARIANT_RANGES`.

        ``overrides`` replace drawn values (the generator's command-line options).
        """
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise OutOfRangeError("seed", seed, "an integer ≥ 0")
        shape = cls(seed=seed)
        if seed != 0:
            rng = np.random.default_rng(seed)
            drawn: dict[str, float] = {}
            for name, (lo, hi) in cls.VARIANT_RANGES.items():
                if name == "rugae_count":
                    drawn[name] = int(rng.integers(lo, hi + 1))
                else:
                    drawn[name] = float(rng.uniform(lo, hi))
            shape = replace(shape, **drawn)
        known = {f.name for f in fields(cls)}
        unknown = set(overrides) - known
        if unknown:
            raise OutOfRangeError("overrides", sorted(unknown), f"shape parameters {sorted(known)}")
        return replace(shape, **{k: v for k, v in overrides.items() if v is not None}).checked()


@dataclass(frozen=True)
class Centreline:
    """The sampled centreline of the lumen, stomach-local frame [m].

    Attributes:
        points_m: (n, 3) sphere centres, equally spaced in arc length.
        radii_m: (n,) sphere radii.
        u: (n,) normalized arc length, 0 at the fundus' centre, 1 at the pylorus.
        tangents: (n, 3) unit tangents.
        outward: (n, 3) unit normals towards the greater curvature (in the J's plane).
        binormal: (n, 3) unit normals of the J's plane (anterior side), ``tangent × outward``.
        length_m: Arc length [m].
        cardia_m: The gastro-oesophageal junction on the lumen's wall.
        oesophagus_m: (2, 3) the oesophageal stub's axis (junction end first).
        duodenum_m: (2, 3) the duodenal stub's axis (pylorus end first).
        stub_radius_m: Radius of both stubs (less than the capsule's, they stay closed to it).
        u_angulus: ``u`` of the incisura angularis (the bend's sharpest point).
        u_pylorus: ``u`` where the pyloric canal begins.
    """

    points_m: np.ndarray
    radii_m: np.ndarray
    u: np.ndarray
    tangents: np.ndarray
    outward: np.ndarray
    binormal: np.ndarray
    length_m: float
    cardia_m: np.ndarray
    oesophagus_m: np.ndarray
    duodenum_m: np.ndarray
    stub_radius_m: float
    u_angulus: float
    u_pylorus: float


def centreline(shape: StomachShape) -> Centreline:
    """Sample the centreline of ``shape`` (see the module docstring)."""
    shape = shape.checked()
    s = shape.scale
    # Control points (mm, before scale): fundus centre, upper body, lower body, bottom of the J,
    # then the antrum rising to the right by an angle set by j_curvature.
    rise = math.radians(18.0 + 42.0 * shape.j_curvature)
    a_len = shape.antrum_length_m * 1e3
    b_len = shape.body_length_m * 1e3
    bottom = np.array([0.0, 0.0, 7.0])
    mid_dir = np.array([-math.cos(0.55 * rise), math.sin(0.55 * rise), 0.04])
    end_dir = np.array([-math.cos(rise), math.sin(rise), -0.025])
    antrum_mid = bottom + 0.5 * a_len * mid_dir / np.linalg.norm(mid_dir)
    pylorus = antrum_mid + 0.5 * a_len * end_dir / np.linalg.norm(end_dir)
    control = np.array(
        [
            [24.0, b_len, -10.0],
            [30.0, 0.70 * b_len, -4.0],
            [22.0, 0.35 * b_len, 2.0],
            bottom,
            antrum_mid,
            pylorus,
        ]
    )
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(control, axis=0), axis=1))]
    spline = CubicSpline(chord, control, bc_type="natural")
    dense_t = np.linspace(0.0, chord[-1], 4000)
    dense = spline(dense_t)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    length_mm = float(arc[-1])
    n = max(2, int(math.ceil(length_mm * s * 1e-3 / SPHERE_SPACING_M)) + 1)
    arc_samples = np.linspace(0.0, length_mm, n)
    t_samples = np.interp(arc_samples, arc, dense_t)
    points = spline(t_samples) * 1e-3 * s
    tangents = spline(t_samples, 1)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    u = arc_samples / length_mm

    # Radius profile: fundus dome, body, narrowing antrum, pyloric canal.
    r_f, r_b, r_a = shape.fundus_radius_m, shape.body_radius_m, shape.antrum_radius_m
    u_bottom = float(np.interp(chord[3], dense_t, arc) / length_mm)
    u_pyl = 0.955
    knots_u = [0.0, 0.12, 0.30, u_bottom - 0.08, u_bottom + 0.06, 0.86, u_pyl, 1.0]
    knots_r = [r_f, 0.97 * r_f, r_b, 0.96 * r_b, r_a, 0.62 * r_a, 0.0075, 0.0065]
    radii = PchipInterpolator(knots_u, knots_r)(u) * s

    # The J's plane: best fit through the control points; outward = towards the greater curvature.
    centred = control - control.mean(axis=0)
    normal = np.linalg.svd(centred)[2][2]
    if normal[2] < 0.0:
        normal = -normal  # anterior side
    outward = np.cross(tangents, normal)
    outward -= (outward * tangents).sum(axis=1, keepdims=True) * tangents
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    i_bottom = int(np.argmin(np.abs(u - u_bottom)))
    if outward[i_bottom, 1] > 0.0:  # at the bottom of the J the greater curvature faces down
        outward = -outward
    binormal = np.cross(tangents, outward)

    # Incisura angularis: where the lesser curvature's wall (c − r·outward) turns sharpest.
    inner = points - radii[:, None] * outward
    d1 = np.gradient(inner, axis=0)
    d2 = np.gradient(d1, axis=0)
    speed = np.linalg.norm(d1, axis=1)
    turning = np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(speed, 1e-12) ** 3
    window = (u > 0.35) & (u < 0.85)
    u_angulus = float(u[window][np.argmax(turning[window])])

    # Cardia: where a ray from the upper body towards the lesser curvature, tilted towards the
    # head, leaves the lumen (the medial wall below the fundus' dome); the oesophagus leaves it
    # along the wall's normal turned further towards the head, so that it clears the dome.
    i_c = int(np.argmin(np.abs(u - 0.2)))
    tilt = math.radians(45.0)
    toward = -outward[i_c] * math.cos(tilt) + np.array([0.0, 1.0, 0.0]) * math.sin(tilt)
    toward /= np.linalg.norm(toward)
    cardia = _exit_point(points, radii, points[i_c], toward)
    normal = _tube_normal(points, radii, cardia)
    oes_dir = normal + np.array([0.0, 1.0, 0.0])
    oes_dir /= np.linalg.norm(oes_dir)
    stub_r = 0.0045 * s
    oesophagus = np.array([cardia - 0.010 * s * normal, cardia + 0.035 * s * oes_dir])
    duo_dir = tangents[-1] + np.array([0.0, 0.0, -0.6])
    duo_dir /= np.linalg.norm(duo_dir)
    duodenum = np.array([points[-1], points[-1] + 0.025 * s * duo_dir])
    return Centreline(
        points_m=points,
        radii_m=radii,
        u=u,
        tangents=tangents,
        outward=outward,
        binormal=binormal,
        length_m=length_mm * 1e-3 * s,
        cardia_m=cardia,
        oesophagus_m=oesophagus,
        duodenum_m=duodenum,
        stub_radius_m=stub_r,
        u_angulus=u_angulus,
        u_pylorus=u_pyl,
    )


def _tube_distance(points: np.ndarray, radii: np.ndarray, x: np.ndarray) -> float:
    """min_k ‖x − c_k‖ − r_k: the swept spheres' distance (no folds) [m]."""
    return float((np.linalg.norm(points - x, axis=1) - radii).min())


def _exit_point(points: np.ndarray, radii: np.ndarray, start: np.ndarray, direction: np.ndarray):
    """Where the ray ``start + t direction`` (start inside) crosses the tube's wall."""
    lo, hi = 0.0, 0.2
    for _ in range(60):  # bisection on t; the wall is crossed once along this ray
        mid = 0.5 * (lo + hi)
        if _tube_distance(points, radii, start + mid * direction) < 0.0:
            lo = mid
        else:
            hi = mid
    return start + 0.5 * (lo + hi) * direction


def _tube_normal(points: np.ndarray, radii: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Outward unit normal of the tube's wall at ``x`` (central differences, 0.1 mm)."""
    h = 1e-4
    g = np.array(
        [
            _tube_distance(points, radii, x + h * e) - _tube_distance(points, radii, x - h * e)
            for e in np.eye(3)
        ]
    )
    return g / np.linalg.norm(g)
