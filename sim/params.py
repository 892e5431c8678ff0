"""Physical parameters, loaded from a TOML file in ``assets/`` (SI units, unit in each key)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import ParameterFileError

ASSETS_DIR = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_PARAMS_FILE = ASSETS_DIR / "params.toml"


@dataclass(frozen=True)
class ActuatorParams:
    """The actuator magnet: a cylinder magnetized along its axis."""

    dipole_moment_a_m2: float
    diameter_m: float
    height_m: float
    mount_gap_m: float

    @property
    def flange_to_center_m(self) -> float:
        """Distance from the tool flange to the magnet's centre along the last joint's axis [m]."""
        return self.mount_gap_m + 0.5 * self.height_m


@dataclass(frozen=True)
class CapsuleParams:
    """The capsule: an internal magnet along its principal axis, slightly heavier than water."""

    dipole_moment_a_m2: float
    length_m: float
    diameter_m: float
    weight_n: float
    buoyancy_n: float

    @property
    def apparent_weight_n(self) -> float:
        """‖f_w‖ = weight − buoyancy [N]."""
        return self.weight_n - self.buoyancy_n

    @property
    def apparent_weight_vector_n(self) -> np.ndarray:
        """f_w [N] in the world frame (z up)."""
        return np.array([0.0, 0.0, -self.apparent_weight_n])


@dataclass(frozen=True)
class ArmParams:
    urdf: str
    flange_frame: str
    q_home_rad: tuple[float, ...]


@dataclass(frozen=True)
class SceneParams:
    tank_center_m: tuple[float, float, float]
    tank_size_m: tuple[float, float, float]

    @property
    def tank_min_m(self) -> np.ndarray:
        return np.asarray(self.tank_center_m) - 0.5 * np.asarray(self.tank_size_m)

    @property
    def tank_max_m(self) -> np.ndarray:
        return np.asarray(self.tank_center_m) + 0.5 * np.asarray(self.tank_size_m)


@dataclass(frozen=True)
class PlantParams:
    """Water, drag and integration settings of the simulated capsule (see
    :mod:`sim.plant.capsule`)."""

    water_density_kg_m3: float
    water_viscosity_pa_s: float
    gravity_m_s2: float
    drag_cd_axial: float
    drag_cd_transverse: float
    capsule_magnet_density_kg_m3: float
    capsule_magnet_remanence_t: float
    dt_s: float
    contact_baumgarte: float
    contact_slop_m: float
    friction_tank: float
    friction_stomach: float


@dataclass(frozen=True)
class DistortionParams:
    """Induced dipoles standing for the wrist's steel (see :mod:`sim.plant.fields`).

    Each ``*_offset_m`` is a point in the named joint's frame (pinocchio ``data.oMi``) [m];
    each ``*_alpha_m3`` the effective susceptibility-volume α [m³] (induced m = α H).
    """

    wrist_2_alpha_m3: float
    wrist_2_offset_m: tuple[float, float, float]
    wrist_3_alpha_m3: float
    wrist_3_offset_m: tuple[float, float, float]

    def points(self) -> tuple[tuple[str, tuple[float, float, float], float], ...]:
        """``(joint name, offset [m], α [m³])`` per induced dipole, wrist_2 first."""
        return (
            ("wrist_2_joint", self.wrist_2_offset_m, self.wrist_2_alpha_m3),
            ("wrist_3_joint", self.wrist_3_offset_m, self.wrist_3_alpha_m3),
        )


@dataclass(frozen=True)
class Params:
    actuator: ActuatorParams
    capsule: CapsuleParams
    arm: ArmParams
    scene: SceneParams
    plant: PlantParams
    distortion: DistortionParams


def _section(data: dict, name: str, cls: type, path: Path):
    if name not in data:
        raise ParameterFileError(str(path), f"missing section [{name}]")
    raw = dict(data[name])
    fields = cls.__dataclass_fields__
    missing = [k for k in fields if k not in raw]
    unknown = [k for k in raw if k not in fields]
    if missing or unknown:
        raise ParameterFileError(str(path), f"[{name}] missing {missing}, unknown {unknown}")
    for key, value in raw.items():
        if isinstance(value, list):
            raw[key] = tuple(float(x) for x in value)
    return cls(**raw)


def load_params(path: str | Path = DEFAULT_PARAMS_FILE) -> Params:
    """Read a parameter file; raise :class:`ParameterFileError` naming what is wrong."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ParameterFileError(str(path), "file not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ParameterFileError(str(path), f"not valid TOML: {exc}") from exc
    return Params(
        actuator=_section(data, "actuator", ActuatorParams, path),
        capsule=_section(data, "capsule", CapsuleParams, path),
        arm=_section(data, "arm", ArmParams, path),
        scene=_section(data, "scene", SceneParams, path),
        plant=_section(data, "plant", PlantParams, path),
        distortion=_section(data, "distortion", DistortionParams, path),
    )
