"""Physical parameters, loaded from a TOML file in ``assets/`` (SI units, unit in each key)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sim.errors import ArmModelError, ParameterFileError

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
    """The arm carrying the magnet (see :mod:`sim.arm.registry` and :mod:`sim.arm.model`).

    Attributes:
        name: The registry's name (``ur5`` …) or, for ``--arm-urdf``, the URDF file's stem.
        urdf: The URDF: relative to example-robot-data's share directory, or an absolute path.
        flange_frame: The URDF frame the magnet is mounted on (the tip).
        q_home_rad: Home configuration [rad], one angle per joint; empty = derived by IK to
            the hover (:mod:`sim.arm.placement`).
        base_xyz_m: The arm base's origin in the world frame [m]; empty = derived (placed over
            the patient so that it reaches the hover).
        mount_xyz_m, mount_rpy_rad: The magnet's mount on the flange: an offset [m] and a
            roll–pitch–yaw [rad] after the axial mount (dipole along the last joint's axis,
            pointing away from the arm); zeros = the paper's mounting.
        continuous_limit_rad: Position limit ± [rad] of a joint the URDF declares continuous
            (it has none).
        default_speed_rad_s: Speed limit [rad/s] of a joint whose URDF gives none (0 or absent).
    """

    name: str
    urdf: str
    flange_frame: str
    q_home_rad: tuple[float, ...]
    base_xyz_m: tuple[float, ...]
    mount_xyz_m: tuple[float, ...]
    mount_rpy_rad: tuple[float, ...]
    continuous_limit_rad: float
    default_speed_rad_s: float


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

    def points(self) -> tuple[tuple[int, tuple[float, float, float], float], ...]:
        """``(joint counted from the last, offset [m], α [m³])`` per induced dipole: the
        second-to-last joint (the UR5's wrist_2) first, then the last (wrist_3)."""
        return (
            (2, self.wrist_2_offset_m, self.wrist_2_alpha_m3),
            (1, self.wrist_3_offset_m, self.wrist_3_alpha_m3),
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


def load_params(
    path: str | Path = DEFAULT_PARAMS_FILE,
    *,
    arm: str | None = None,
    arm_urdf: str | Path | None = None,
    arm_tip: str | None = None,
) -> Params:
    """Read a parameter file; raise :class:`ParameterFileError` naming what is wrong.

    ``arm`` (a :class:`sim.arm.registry.ArmName`) or ``arm_urdf`` with ``arm_tip`` (any URDF
    and the frame the magnet is mounted on) replace the file's ``[arm]``; the new arm's base
    placement and home are then derived (:mod:`sim.arm.placement`). The URDF itself is read
    when the arm is built (:class:`sim.arm.model.ArmMagnet`), which reports a bad one.
    """
    params = _load_file(Path(path))
    if arm is None and arm_urdf is None and arm_tip is None:
        return params
    return replace(params, arm=_arm_choice(params.arm, arm, arm_urdf, arm_tip))


def _arm_choice(
    file_arm: ArmParams, arm: str | None, arm_urdf: str | Path | None, arm_tip: str | None
) -> ArmParams:
    from sim.arm.registry import ARMS, arm_name  # the registry is data only: no cycle

    if arm is not None and (arm_urdf is not None or arm_tip is not None):
        raise ArmModelError(str(arm), "give either an arm name or a URDF with its tip, not both")
    if arm is not None:
        name = arm_name(arm)
        if name.value == file_arm.name:
            return file_arm
        spec = ARMS[name]
        return replace(
            file_arm, name=name.value, urdf=spec.urdf, flange_frame=spec.tip_frame,
            q_home_rad=(), base_xyz_m=(),
        )  # fmt: skip
    if arm_urdf is None or not arm_tip:
        raise ArmModelError(str(arm_urdf or arm_tip), "a URDF needs its tip frame and vice versa")
    urdf = Path(arm_urdf).expanduser().resolve()
    return replace(
        file_arm, name=urdf.stem, urdf=str(urdf), flange_frame=str(arm_tip),
        q_home_rad=(), base_xyz_m=(),
    )  # fmt: skip


def _load_file(path: Path) -> Params:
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
