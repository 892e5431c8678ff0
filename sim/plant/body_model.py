"""The capsule as a rigid body in water: mass, added mass, inertia and drag coefficients.

Geometry. The capsule (24 mm × 11 mm) is taken as a prolate spheroid of semi-axes a = L/2 along its
principal axis and b = D/2 across it for the fluid forces: its volume 4/3 π a b² = 1.520 cm³
displaces 1.517 g of water, i.e. 0.01489 N — the paper's measured buoyancy 0.0148 N to 0.6 %, so
the spheroid is the right body for the flow too. The buoyancy itself is the parameter file's
value, its displaced mass m_f = buoyancy / g.

Mass and inertia. Mass m = weight / g. The paper's capsule is air-filled around a cube NdFeB
magnet (sec. 3): the cube's volume is μ0 ‖m_c‖ / B_r (a uniformly magnetized body), its mass from
the NdFeB density; the rest of the mass is a thin-walled shell, taken as a thin tube of radius b
and length L (I_axial = m_s b², I_transverse = m_s (b²/2 + L²/12)); the cube adds m_mag s²/6 about
any axis. Centre of mass = centre of buoyancy = the geometric centre (the cube sits there), so
weight and buoyancy exert no torque.

Added mass (ideal flow around the spheroid; Lamb, *Hydrodynamics*, 6th ed. 1932, §§114–115 and
§373; tabulated in Newman, *Marine Hydrodynamics*, 1977, §4.13, Table 4.1). With e the
eccentricity, α0 = 2(1−e²)/e³ (½ ln((1+e)/(1−e)) − e), β0 = 1/e² − (1−e²)/(2e³) ln((1+e)/(1−e)):
axial k1 = α0/(2−α0), transverse k2 = β0/(2−β0), rotation about a transverse axis
k' = e⁴(β0−α0) / ((2−e²)(2e² − (2−e²)(β0−α0))) (of the displaced fluid's inertia
m_f (a²+b²)/5), none about the axis of revolution. For this capsule (a/b = 2.18): k1 = 0.187,
k2 = 0.727, k' = 0.288 (for a/b = 2 the same formulas give Lamb's 0.210, 0.704, 0.240).

Drag: linear + quadratic, per body axis, in the cross-flow form (axial and transverse components
of the body-frame velocity handled separately).

* Linear (viscous) terms: the exact Stokes resistances of a prolate spheroid (Oberbeck 1876;
  Happel & Brenner, *Low Reynolds Number Hydrodynamics*, 1965, §4.30; Perrin 1934 for rotation),
  with L = ln((1+e)/(1−e)):
  axial 16πμ a e³ / ((1+e²)L − 2e), broadside 32πμ a e³ / (2e + (3e²−1)L);
  rotation about the axis 32πμ a b² e³ / (3(2e − (1−e²)L)), about a transverse axis
  32πμ a³ e³ (2−e²) / (3((1+e²)L − 2e)). Numbers: 1.29e-4 and 1.50e-4 N·s/m; 7.2e-9 and
  1.50e-8 N·m·s. (Their orientation average reproduces Perrin's translational friction factor,
  checked in the tests.)
* Quadratic (form) terms: ½ ρ C_d A |u| u with A the projected area (π b² axial, π a b broadside).
  The capsule sinks at Re = U d_eq / ν ≈ 1.1e3–1.6e3, where the Hölzer & Sommerfeld (2008,
  *Powder Technol.* 184:361) correlation for non-spherical particles gives C_d(Re); C_d per axis
  (``[plant] drag_cd_axial`` = 0.82, ``drag_cd_transverse`` = 0.75) is the value for which
  Stokes + quadratic equals that correlation at the terminal speed (0.112 m/s axial, 0.079 m/s
  broadside); between 0.2× and 2× that speed the two laws agree within 15 %.
* Rotation about a transverse axis, quadratic: the cross-flow drag ½ ρ C_d,⊥ (2 b √(1−x²/a²))
  |ωx| ωx integrated over the spheroid's length, torque (4/15) ρ C_d,⊥ b a⁴ |ω| ω
  (2.3e-8 N·m·s²).
* Rotation about a transverse axis, linear, oscillatory: the magnetic alignment makes the capsule
  rock at ω_n = √(μ0 ‖m_c‖ ‖H‖ / J) (≈ 20 rad/s at ‖p‖ = 0.25 m), where the viscous layer is
  δ = √(2ν/ω_n) ≈ 0.3 mm thick, far thinner than the body, and the steady Stokes torque
  underestimates the dissipation. For a sphere of radius R in rotary oscillation the dissipative
  torque is the steady one times ≈ 1 + R/(3δ) for R ≫ δ (Landau & Lifshitz, *Fluid Mechanics*,
  §24, problem on a sphere's rotary oscillations). The plant multiplies the steady transverse
  coefficient by 1 + G √ω_n with G = r_eq / (3 √(2ν)) (``rot_boundary_layer_gain_s05``, r_eq the
  equal-volume radius), ω_n taken from the field it sees: ≈ ×8.5 at 0.25 m, ×15 at 0.12 m.

Steady coefficients in an unsteady flow are the usual simplification; the Basset history force
and the Munk moment's viscous corrections are left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.errors import OutOfRangeError
from sim.magnetics.dipole import MU0
from sim.params import Params
from sim.validation import positive_scalar


def prolate_added_mass_coefficients(a_m: float, b_m: float) -> tuple[float, float, float]:
    """(k1 axial, k2 transverse, k' transverse rotation) of a prolate spheroid, a > b (Lamb)."""
    a = positive_scalar("a_m", a_m)
    b = positive_scalar("b_m", b_m)
    if not a > b:
        raise OutOfRangeError("b_m", b_m, f"less than a_m = {a} (a prolate spheroid)")
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e * e) / e**3 * (0.5 * log - e)
    beta0 = 1.0 / (e * e) - (1.0 - e * e) / (2.0 * e**3) * log
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    d = beta0 - alpha0
    k_rot = e**4 * d / ((2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * d))
    return k1, k2, k_rot


def prolate_stokes_resistances(
    a_m: float, b_m: float, viscosity_pa_s: float
) -> tuple[float, float, float, float]:
    """Stokes resistances of a prolate spheroid (Happel & Brenner §4.30; Perrin 1934).

    Returns (axial [N·s/m], broadside [N·s/m], spin about the axis [N·m·s], rotation about a
    transverse axis [N·m·s]).
    """
    a = positive_scalar("a_m", a_m)
    b = positive_scalar("b_m", b_m)
    mu = positive_scalar("viscosity_pa_s", viscosity_pa_s)
    if not a > b:
        raise OutOfRangeError("b_m", b_m, f"less than a_m = {a} (a prolate spheroid)")
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1.0 + e) / (1.0 - e))
    axial = 16.0 * math.pi * mu * a * e**3 / ((1.0 + e * e) * log - 2.0 * e)
    broadside = 32.0 * math.pi * mu * a * e**3 / (2.0 * e + (3.0 * e * e - 1.0) * log)
    spin = 32.0 * math.pi * mu * a * b * b * e**3 / (3.0 * (2.0 * e - (1.0 - e * e) * log))
    tumble = (
        32.0 * math.pi * mu * a**3 * e**3 * (2.0 - e * e) / (3.0 * ((1.0 + e * e) * log - 2.0 * e))
    )
    return axial, broadside, spin, tumble


def terminal_speed_m_s(linear_n_s_m: float, quadratic_n_s2_m2: float, force_n: float) -> float:
    """Speed U where c1 U + c2 U² = F (the drag law's terminal speed) [m/s]."""
    c1, c2, f = linear_n_s_m, quadratic_n_s2_m2, force_n
    return 2.0 * f / (c1 + math.sqrt(c1 * c1 + 4.0 * c2 * f))


@dataclass(frozen=True)
class CapsuleBody:
    """Every constant of the capsule's dynamics, body frame (principal axis = body +z).

    "axial" is along body z, "transverse" about/along body x and y. Masses and inertias include
    the added (fluid) parts. Units: kg, kg·m², N·s/m, N·s²/m², N·m·s, N·m·s².
    """

    mass_kg: float
    displaced_mass_kg: float
    semi_axis_a_m: float
    semi_axis_b_m: float
    added_mass_k: tuple[float, float, float]
    mass_axial_kg: float
    mass_transverse_kg: float
    inertia_axial_kg_m2: float
    inertia_transverse_kg_m2: float
    drag_linear_axial: float
    drag_linear_transverse: float
    drag_quadratic_axial: float
    drag_quadratic_transverse: float
    rot_drag_linear_axial: float
    rot_drag_linear_transverse: float
    rot_drag_quadratic_transverse: float
    rot_boundary_layer_gain_s05: float
    apparent_weight_n: float
    moment_a_m2: float

    @property
    def segment_half_length_m(self) -> float:
        """Half-length of the segment whose swept sphere of radius b is the contact shape [m]."""
        return self.semi_axis_a_m - self.semi_axis_b_m

    @property
    def radius_m(self) -> float:
        """Radius of the swept sphere (the capsule's radius) [m]."""
        return self.semi_axis_b_m


def capsule_body(params: Params) -> CapsuleBody:
    """The capsule's constants from the parameter file (module docstring for every formula)."""
    cap, pl = params.capsule, params.plant
    g = positive_scalar("gravity_m_s2", pl.gravity_m_s2)
    rho = positive_scalar("water_density_kg_m3", pl.water_density_kg_m3)
    a, b = 0.5 * cap.length_m, 0.5 * cap.diameter_m
    mass = cap.weight_n / g
    m_f = cap.buoyancy_n / g
    k1, k2, k_rot = prolate_added_mass_coefficients(a, b)
    side = (MU0 * cap.dipole_moment_a_m2 / pl.capsule_magnet_remanence_t) ** (1.0 / 3.0)
    m_mag = pl.capsule_magnet_density_kg_m3 * side**3
    if m_mag >= mass:
        raise OutOfRangeError(
            "capsule_magnet_density_kg_m3", m_mag, f"a magnet lighter than the capsule ({mass} kg)"
        )
    m_shell = mass - m_mag
    i_cube = m_mag * side * side / 6.0
    i_axial = m_shell * b * b + i_cube
    i_trans = m_shell * (0.5 * b * b + (2.0 * a) ** 2 / 12.0) + i_cube
    i_fluid = m_f * (a * a + b * b) / 5.0
    lin_ax, lin_tr, rot_ax, rot_tr = prolate_stokes_resistances(a, b, pl.water_viscosity_pa_s)
    quad_ax = 0.5 * rho * pl.drag_cd_axial * math.pi * b * b
    quad_tr = 0.5 * rho * pl.drag_cd_transverse * math.pi * a * b
    rot_quad = 4.0 / 15.0 * rho * pl.drag_cd_transverse * b * a**4
    r_eq = (a * b * b) ** (1.0 / 3.0)
    nu = pl.water_viscosity_pa_s / rho
    return CapsuleBody(
        mass_kg=mass,
        displaced_mass_kg=m_f,
        semi_axis_a_m=a,
        semi_axis_b_m=b,
        added_mass_k=(k1, k2, k_rot),
        mass_axial_kg=mass + k1 * m_f,
        mass_transverse_kg=mass + k2 * m_f,
        inertia_axial_kg_m2=i_axial,
        inertia_transverse_kg_m2=i_trans + k_rot * i_fluid,
        drag_linear_axial=lin_ax,
        drag_linear_transverse=lin_tr,
        drag_quadratic_axial=quad_ax,
        drag_quadratic_transverse=quad_tr,
        rot_drag_linear_axial=rot_ax,
        rot_drag_linear_transverse=rot_tr,
        rot_drag_quadratic_transverse=rot_quad,
        rot_boundary_layer_gain_s05=r_eq / (3.0 * math.sqrt(2.0 * nu)),
        apparent_weight_n=cap.apparent_weight_n,
        moment_a_m2=cap.dipole_moment_a_m2,
    )
