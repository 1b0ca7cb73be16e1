"""Figures beyond flutter (plotting only: every function takes computed data, returns a Figure).

Styles (colour, line, marker per model and engine) come from ``crossval.plots.style``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap, LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from crossval.plots import style

#: near, post-flutter, escaped, unfinished, post-buckling (the class codes of maps.py)
CLASS_COLORS = ("#e8f4e8", "#fdae6b", "#9e9ac8", "#bdbdbd", "#6baed6")


def _fig(size=(6.4, 3.6), nrows=1, ncols=1, **kw):
    fig = Figure(figsize=size, layout="constrained")
    return fig, np.atleast_2d(fig.subplots(nrows, ncols, squeeze=False, **kw))


def stability_map(x, y, klass, amp, labels, class_names, title: str, log_y: bool,
                  boundaries: dict[str, tuple] | None = None, marks=None,
                  mark_legend: dict[str, str] | None = None) -> Figure:
    """Two panels: the class of every cell, and the late-window amplitude max(|q1|, |q2|)
    (log colour scale, blank where the run escaped). ``boundaries``: name -> (x, y) curves
    drawn on both (the linear flutter/divergence boundaries); ``marks``: engine name ->
    (x (k,), y (k,), edge colours (k,)) of that engine's cells, drawn with the engine's marker
    (``style``) and coloured by agreement; ``mark_legend``: colour -> meaning."""
    fig, axes = _fig((10.0, 4.8), 1, 2)
    a, b = axes[0]
    a.pcolormesh(x, y, klass.T, cmap=ListedColormap(CLASS_COLORS), vmin=-0.5,
                 vmax=len(CLASS_COLORS) - 0.5,
                 shading="nearest", rasterized=True)
    top = np.full(klass.shape, np.nan)
    bounded = np.isfinite(amp).all(axis=2)
    top[bounded] = amp[bounded].max(axis=1)
    finite = top[np.isfinite(top) & (top > 0)]
    norm = LogNorm(vmin=max(finite.min(), 1e-3), vmax=finite.max()) if finite.size else None
    pc = b.pcolormesh(x, y, top.T, cmap="viridis", norm=norm, shading="nearest", rasterized=True)
    fig.colorbar(pc, ax=b, label="late-window max |q| (rad)")
    for ax in (a, b):
        for (name, (bx, by)), ls in zip((boundaries or {}).items(), ("-", "--", "-.", ":")):
            ax.plot(bx, by, color="#000000" if ax is a else "#ffffff", ls=ls, lw=1.2, label=name)
        for name, (mx, my, mc) in (marks or {}).items():
            ax.scatter(mx, my, s=20, marker=style(name)["marker"], facecolors="none",
                       edgecolors=mc, linewidths=1.1)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        if log_y:
            ax.set_yscale("log")
        ax.set_xlim(np.min(x), np.max(x))
        ax.set_ylim(np.min(y), np.max(y))
    handles, _ = a.get_legend_handles_labels()
    handles += [Patch(color=c, label=n) for c, n in zip(CLASS_COLORS, class_names)]
    if marks:
        from matplotlib.lines import Line2D
        handles += [Line2D([], [], ls="none", marker=style(n)["marker"], mfc="none",
                           mec="#000000", label=style(n)["label"]) for n in marks]
        handles += [Line2D([], [], ls="none", marker="o", mfc="none", mec=c, label=m)
                    for c, m in (mark_legend or {}).items()]
    # below the panels, outside the data (the boundary lines are white on the right panel)
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=7.5, frameon=False)
    a.set_title(title, fontsize=9)
    b.set_title("late-window amplitude", fontsize=9)
    return fig


def amplitude_vs_load(curves: dict[str, tuple], title: str, slope_ref: float = 0.5) -> Figure:
    """Late-window amplitude of q1 vs dF = F/F_fl - 1 (log-log); curves: name -> (dF, A,
    error bar or None). A dashed line of slope ``slope_ref`` through the first exact point."""
    fig, axes = _fig()
    ax = axes[0, 0]
    for name, (dF, A, err) in curves.items():
        s = style(name)
        ax.errorbar(dF, A, yerr=err, color=s["color"], ls=s["ls"], marker=s["marker"], ms=4,
                    lw=s["lw"], capsize=2, label=s["label"])
    if "exact" in curves:
        dF, A, _ = curves["exact"]
        d = np.geomspace(min(dF), max(dF), 20)
        ax.plot(d, A[0] * (d / dF[0]) ** slope_ref, color="#777777", ls=":", lw=1,
                label=f"slope {slope_ref:g} (theory, dF -> 0)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("dF = F / F_fl - 1")
    ax.set_ylabel("late-window max |q1| (rad)")
    ax.set_title(title, fontsize=9)
    fig.legend(loc="outside right center", fontsize=7.5, frameon=False)
    return fig


def portraits(runs: dict[str, tuple], title: str) -> Figure:
    """Phase portrait (q1, q1') and Poincare section (q2, q2' at q1 = 0 upwards) per run;
    runs: label -> (name for the style, t, y (n, 4), section points (k, 4))."""
    fig, axes = _fig((10.0, 4.0), 1, 2)
    a, b = axes[0]
    for lab, (name, t, y, sec) in runs.items():
        s = style(name)
        a.plot(y[:, 0], y[:, 2], color=s["color"], lw=0.4, alpha=0.7, label=lab)
        b.plot(sec[:, 1], sec[:, 3], ls="none", marker=s["marker"], ms=2.5, color=s["color"],
               label=lab)
    a.set_xlabel("q1 (rad)")
    a.set_ylabel("q1' (rad/s)")
    a.set_title(f"{title}: phase portrait over the late window", fontsize=9)
    b.set_xlabel("q2 (rad) at q1 = 0, q1' > 0")
    b.set_ylabel("q2' (rad/s)")
    b.set_title("Poincare section", fontsize=9)
    handles, labels = b.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=7.5,
               frameon=False, markerscale=2.5)
    return fig
