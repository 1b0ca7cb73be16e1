"""Figures of the damped column; numbers come in, matplotlib figures go out."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from crossval.plots import label, style


def _axes(figsize):
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots()


def _legend(ax, ncols: int = 2, **_):
    """The legend below the axes, outside the data."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.figure.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize=7,
                         frameon=False)


def flutter_load_over_damping(betas, zetas, fmap, limit, f_ziegler: float,
                              beta_no_paradox: float, f_paradox_beta1: float):
    """f_c(beta) for each zeta (lines), the vanishing-damping limit f_0(beta) (dashed), Ziegler's
    undamped load (dotted) and 41/28 at beta = 1 (marker)."""
    fig, ax = _axes((7.0, 4.2))
    cmap = matplotlib.colormaps["viridis"]
    for i, z in enumerate(zetas):
        ax.plot(betas, fmap[i], color=cmap(i / max(1, len(zetas) - 1)), lw=1.4,
                label=f"ζ = {z:g}")
    ax.plot(betas, limit, "k--", lw=1.6, label="ζ → 0 (Eq. D2)")
    ax.axhline(f_ziegler, color="C3", ls=":", lw=1.6, label=f"Ziegler, undamped: {f_ziegler:.4f}")
    ax.plot([1.0], [f_paradox_beta1], "o", color="C3", ms=7,
            label=f"41/28 = {f_paradox_beta1:.4f} at β = 1")
    ax.axvline(beta_no_paradox, color="0.5", ls="-.", lw=1.0,
               label=f"β = {beta_no_paradox:.4f}: limit = Ziegler")
    ax.set_xscale("log")
    ax.set_xlabel("β = c2 / c1")
    ax.set_ylabel("damped flutter load f = F L / k")
    ax.set_title("Flutter load over the damper ratio and size (γ = 0)")
    _legend(ax, loc="lower left")
    return fig


def paradox_growth(rows, loads):
    """Measured growth rate per simulator at each paradox load (markers) against the linear
    eigenvalue (black bar); symlog axis so that +-7e-4 and 0.2 1/s both show."""
    fig, ax = _axes((7.0, 4.0))
    sims = sorted({r["simulator"] for r in rows}, key=lambda s: [r["simulator"] for r in rows].index(s))
    width = 0.8 / max(1, len(sims))
    for j, load in enumerate(loads):
        lin = next(r["sigma_linear"] for r in rows if r["case"] == load)
        ax.hlines(lin, j - 0.45, j + 0.45, colors="k", lw=2.0,
                  label="linear eigenvalue" if j == 0 else None)
        for i, s in enumerate(sims):
            r = next((r for r in rows if r["case"] == load and r["simulator"] == s), None)
            if r is None or r["sigma"] is None:
                continue
            st = style(s)
            ax.plot(j - 0.4 + (i + 0.5) * width, r["sigma"], marker=st.get("marker", "o"),
                    color=st.get("color"), ls="none", ms=6, label=label(s) if j == 0 else None)
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xticks(range(len(loads)))
    ax.set_xticklabels([r["label"] for r in [next(x for x in rows if x["case"] == c) for c in loads]],
                       fontsize=8)
    ax.set_ylabel("growth rate σ (1/s)")
    ax.set_title("Destabilization paradox: ζ = 0.01 at A and B, γ = 0")
    _legend(ax, ncols=2)
    return fig


def cycle_amplitudes(rows, fit=None):
    """Limit-cycle amplitude of q2 vs dF = F/F_c - 1 (log-log), inside (filled) and outside
    (open) starts, per simulator; optional (C, p) fit line A = C dF^p."""
    fig, ax = _axes((6.4, 4.0))
    for s in dict.fromkeys(r["simulator"] for r in rows):
        st = style(s)
        pts = sorted((r["dF"], r["inside"], r["outside"]) for r in rows if r["simulator"] == s)
        d = [p[0] for p in pts]
        ax.plot(d, [p[1] for p in pts], marker=st.get("marker", "o"), color=st.get("color"),
                ls=st.get("ls", "-"), lw=1.0, label=label(s))
        ax.plot(d, [p[2] for p in pts], marker=st.get("marker", "o"), color=st.get("color"),
                ls="none", mfc="none", ms=9)
    if fit is not None:
        C, p, d = fit
        d = np.geomspace(min(d), max(d), 20)
        ax.plot(d, C * d**p, "k:", lw=1.2, label=f"fit A = {C:.3g} dF^{p:.3f}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("dF = F / F_c - 1")
    ax.set_ylabel("cycle amplitude of q2 (rad)")
    ax.set_title("Damped post-flutter limit cycle (ζ = 0.1, g on): filled inside, open outside")
    _legend(ax)
    return fig
