"""Figures of the Hopf study (``crossval.hopf_study``): l1 and sign(l1) maps; plotting only."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_maps(res, out: Path) -> list[Path]:
    """One figure file per plane (``maps_figure``). Returns the paths."""
    import matplotlib.pyplot as plt
    paths = []
    for plane in dict.fromkeys(m.plane for m in res.maps):
        fig = maps_figure(res, plane)
        path = Path(out) / f"hopf_l1_{plane}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def maps_figure(res, plane: str):
    """The figure of one plane: l1 maps (symlog, one per gamma) over sign(l1) maps, the l1 = 0
    contour (subcritical where l1 > 0), hatched cells without a flutter load."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, SymLogNorm

    if True:
        maps = [m for m in res.maps if m.plane == plane]
        fig, axes = plt.subplots(2, len(maps), figsize=(4.2 * len(maps), 7.2), squeeze=False)
        labels = {"mu": "mu = m_B / m_C", "j": "J / (m L^2)", "kappa": "kappa = k_B / k_A",
                  "beta": "beta = c2 / c1"}
        for col, m in enumerate(maps):
            a = m.array()
            X, Y = np.meshgrid(m.x, m.y)
            big = float(np.nanmax(np.abs(a))) if np.any(np.isfinite(a)) else 1.0
            norm = SymLogNorm(linthresh=1e-5, vmin=-big, vmax=big, base=10)
            sign = np.sign(a)
            for row, (data, kw) in enumerate((
                    (a, dict(cmap="RdBu_r", norm=norm)),
                    (sign, dict(cmap=ListedColormap(["tab:blue", "white", "tab:red"]),
                                vmin=-1.5, vmax=1.5)))):
                ax = axes[row][col]
                pc = ax.pcolormesh(X, Y, data, shading="nearest", **kw)
                if np.nanmin(a) < 0 < np.nanmax(a):
                    ax.contour(X, Y, a, levels=[0.0], colors="k", linewidths=1.2)
                if np.any(np.isnan(a)):
                    ax.contourf(X, Y, np.isnan(a).astype(float), levels=[0.5, 1.5],
                                colors="none", hatches=["//"])
                if m.x_name in ("mu", "kappa"):
                    ax.set_xscale("log")
                if m.y_name == "beta":
                    ax.set_yscale("log")
                ax.set_xlabel(labels[m.x_name])
                ax.set_ylabel(labels[m.y_name])
                c = m.counts()
                ax.set_title(f"gamma = {m.gamma:g}: " + (
                    "l1 T (symlog)" if row == 0 else
                    f"sign(l1): {c['subcritical']} subcritical (red), "
                    f"{c['supercritical']} super"), fontsize=9)
                if row == 0:
                    fig.colorbar(pc, ax=ax, label="l1 T (1/rad^2)")
        fig.suptitle(f"first Lyapunov coefficient, zeta1 = {maps[0].zeta:g}"
                     + (" = zeta2" if plane == "mu_j" else ", zeta2 = beta zeta1")
                     + "; hatched: no flutter load", fontsize=10)
        fig.tight_layout()
    return fig
