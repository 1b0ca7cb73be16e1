"""Figures of the Hopf study (``crossval.hopf_study``): l1 and sign(l1) maps; plotting only."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_maps(res, out: Path) -> list[Path]:
    """One figure per plane: a row of l1 maps (one per gamma) with the l1 = 0 contour
    (subcritical where l1 > 0) and hatched cells without a flutter load. Returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    paths = []
    for plane in dict.fromkeys(m.plane for m in res.maps):
        maps = [m for m in res.maps if m.plane == plane]
        fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 3.8), squeeze=False)
        for ax, m in zip(axes[0], maps):
            a = m.array()
            lo = np.nanmin(a) if np.any(np.isfinite(a)) else -1.0
            hi = np.nanmax(a) if np.any(np.isfinite(a)) else 1.0
            norm = TwoSlopeNorm(vcenter=0.0, vmin=min(lo, -1e-12), vmax=max(hi, 1e-12))
            X, Y = np.meshgrid(m.x, m.y)
            pc = ax.pcolormesh(X, Y, a, cmap="RdBu_r", norm=norm, shading="nearest")
            if np.nanmin(a) < 0 < np.nanmax(a):
                ax.contour(X, Y, a, levels=[0.0], colors="k", linewidths=1.2)
            ax.contourf(X, Y, np.isnan(a).astype(float), levels=[0.5, 1.5], colors="none",
                        hatches=["//"])
            if m.x_name in ("mu", "kappa"):
                ax.set_xscale("log")
            if m.y_name == "beta":
                ax.set_yscale("log")
            labels = {"mu": "mu = m_B / m_C", "j": "J / (m L^2)", "kappa": "kappa = k_B / k_A",
                      "beta": "beta = c2 / c1"}
            ax.set_xlabel(labels[m.x_name])
            ax.set_ylabel(labels[m.y_name])
            c = m.counts()
            ax.set_title(f"gamma = {m.gamma:g}: {c['subcritical']} subcritical, "
                         f"{c['supercritical']} supercritical", fontsize=9)
            fig.colorbar(pc, ax=ax, label="l1 T (1/rad^2), < 0 supercritical")
        fig.suptitle(f"first Lyapunov coefficient, zeta1 = {maps[0].zeta:g}"
                     + (" = zeta2" if plane == "mu_j" else ", zeta2 = beta zeta1")
                     + "; hatched: no flutter load", fontsize=10)
        fig.tight_layout()
        path = Path(out) / f"hopf_l1_{plane}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
