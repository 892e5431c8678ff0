"""σ5 of the nondimensional J̃_F on a plane containing m_a (the paper's Fig. 2).

J̃_F depends only on the direction p̂ relative to m̂_a, so one plane through the dipole axis
shows every case. σ6 is always zero (ĥ cannot change along itself); σ5 > 0 everywhere means a
single magnet can always exert 5-DOF control, whatever arm carries it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.magnetics.dipole import nondimensional_jacobian

#: Any positive magnitudes give the same J̃_F; these are the paper's.
_MA, _MC = 26.2, 0.126


@dataclass(frozen=True)
class Sigma5Map:
    """σ5 sampled on the x–z plane with m̂_a = +z.

    Attributes:
        x, z: Grid coordinates (nondimensional, ‖p‖ units), 1-D.
        sigma5: Array (len(z), len(x)); NaN inside the excluded core around the magnet.
        sigma6_max: Largest σ6 over the grid (zero up to rounding).
    """

    x: np.ndarray
    z: np.ndarray
    sigma5: np.ndarray
    sigma6_max: float

    def metrics(self) -> dict[str, float | list[float]]:
        k = int(np.nanargmin(self.sigma5))
        iz, ix = np.unravel_index(k, self.sigma5.shape)
        p = np.array([self.x[ix], 0.0, self.z[iz]])
        angle = float(np.degrees(np.arccos(abs(p[2]) / np.linalg.norm(p))))
        return {
            "sigma5_min": float(np.nanmin(self.sigma5)),
            "sigma5_max": float(np.nanmax(self.sigma5)),
            "sigma5_min_at_p_hat": (p / np.linalg.norm(p)).tolist(),
            "sigma5_min_angle_from_dipole_axis_deg": angle,
            "sigma6_max": float(self.sigma6_max),
            "grid_points": int(np.isfinite(self.sigma5).sum()),
        }


def sigma5_map(n: int = 201, core_radius: float = 0.08) -> Sigma5Map:
    """Sample σ5 on an ``n``×``n`` grid over [−1, 1]² (x–z plane), m̂_a = +z."""
    x = np.linspace(-1.0, 1.0, n)
    z = np.linspace(-1.0, 1.0, n)
    xx, zz = np.meshgrid(x, z)
    p = np.stack([xx, np.zeros_like(xx), zz], axis=-1)
    mask = np.linalg.norm(p, axis=-1) >= core_radius
    jac = nondimensional_jacobian(p[mask], np.array([0.0, 0.0, 1.0]), _MA, _MC)
    sv = np.linalg.svd(jac, compute_uv=False)
    sigma5 = np.full(xx.shape, np.nan)
    sigma5[mask] = sv[:, 4]
    return Sigma5Map(x, z, sigma5, sigma6_max=float(sv[:, 5].max()))


def plot_sigma5(result: Sigma5Map, path: str) -> None:
    """Write the map as a PNG with a logarithmic colour scale and the dipole drawn at the centre."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, ax = plt.subplots(figsize=(6.0, 5.2), dpi=120)
    mesh = ax.pcolormesh(
        result.x,
        result.z,
        result.sigma5,
        norm=LogNorm(vmin=0.1, vmax=1.0),
        cmap="viridis",
        shading="auto",
    )
    fig.colorbar(mesh, ax=ax, label="σ5 of J̃_F (log scale)")
    ax.annotate(
        "",
        xy=(0, 0.12),
        xytext=(0, -0.12),
        arrowprops={"arrowstyle": "->", "color": "red", "lw": 2},
    )
    ax.text(0.05, 0.12, "m_a", color="red")
    ax.set_xlabel("x / ‖p‖ (perpendicular to m_a)")
    ax.set_ylabel("z / ‖p‖ (along m_a)")
    ax.set_aspect("equal")
    m = result.metrics()
    ax.set_title(f"σ5 of J̃_F: min {m['sigma5_min']:.3f}, max {m['sigma5_max']:.3f}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
