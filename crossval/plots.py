"""Figures of the report (matplotlib, Agg backend). Plotting only: every function takes
data that has already been computed and returns a ``Figure``; no simulation happens here.

One style per model and integrator (``STYLES``) and per engine (its class data,
``Engine.style`` and ``Engine.label``), used by every figure, so that a colour and a line
style always mean the same simulator.
"""

from __future__ import annotations

import io
import zlib

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon  # noqa: E402

#: the style table of models and integrators: name -> colour, line style, marker, label
#: (engines carry theirs on their class)
STYLES: dict[str, dict] = {
    # analytic models
    "exact": dict(color="#000000", ls="-", marker="o", lw=2.2, label="exact ODE"),
    "paper": dict(color="#d62728", ls="--", marker="s", lw=1.5, label="paper, Eq. (41)"),
    "consistent": dict(color="#ff7f0e", ls="-.", marker="D", lw=1.5, label="consistent cubic"),
    "linear": dict(color="#8c8c8c", ls=":", marker="v", lw=1.8, label="linear"),
    # analytic integrators (work-precision study)
    "DOP853": dict(color="#9467bd", ls="-", marker="P", lw=1.3, label="exact + DOP853"),
    "Radau": dict(color="#8c564b", ls="-", marker="X", lw=1.3, label="exact + Radau"),
    "RK4": dict(color="#e377c2", ls="-", marker="*", lw=1.3, label="exact + RK4"),
}

_FALLBACK_COLORS = ("#bcbd22", "#7f3c8d", "#11a579", "#3969ac", "#f2b701", "#e73f74")

#: dpi of the embedded PNGs (modest: the report is committed)
DPI = 80
#: the standard size of one panel figure (inches)
PANEL = (6.4, 3.6)


def style(name: str) -> dict:
    """The style of ``name``: the table above for models and integrators, the engine's own
    class data (``Engine.style``, ``Engine.label``) for engines; an unknown name (or an engine
    that cannot be imported here) gets a fixed colour derived from the name."""
    if name in STYLES:
        return STYLES[name]
    engine = _engine_class(name)
    if engine is not None and engine.style:
        return {"ls": "-", "marker": "o", "lw": 1.5, **engine.style, "label": engine.label}
    color = _FALLBACK_COLORS[zlib.crc32(name.encode()) % len(_FALLBACK_COLORS)]
    return dict(color=color, ls="-", marker="o", lw=1.3, label=name)


def _engine_class(name: str):
    from models.engines import ENGINES, get_engine
    if name not in ENGINES:
        return None
    try:
        return get_engine(name)
    except ImportError:
        return None


def label(name: str) -> str:
    return style(name)["label"]


def _line_kw(name: str, marker: bool = False, **over) -> dict:
    s = style(name)
    kw = dict(color=s["color"], ls=s["ls"], lw=s["lw"], label=s["label"])
    if marker:
        kw.update(marker=s["marker"], ms=5)
    kw.update(over)
    return kw


def _new(figsize=PANEL, nrows=1, ncols=1, **kw):
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _fig_legend(fig: Figure, axes, ncols: int = 3):
    """One legend below the axes (outside them, so it never hides data)."""
    seen, handles = {}, []
    for ax in np.atleast_1d(axes).ravel():
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in seen and not lab.startswith("_"):
                seen[lab] = h
                handles.append(h)
    if handles:
        fig.legend(handles, list(seen), loc="outside lower center", ncols=ncols, fontsize=7.5,
                   frameon=False)


def _tidy_log(ax):
    """No minor tick labels on a log axis that spans a decade or more (they overlap)."""
    from matplotlib.ticker import NullFormatter
    for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        if axis.get_scale() == "log" and lim[0] > 0 and lim[1] / lim[0] >= 10:
            axis.set_minor_formatter(NullFormatter())


#: the mathtext parser of the first renderer, shared by every later one (figure_to_png)
_MATHTEXT: list = []


def figure_to_png(fig: Figure, dpi: int = DPI) -> bytes:
    """PNG bytes of ``fig`` with an adaptive 256-colour palette (a few times smaller).

    The figure is drawn ONCE, on an Agg canvas at ``dpi`` on white, its layout engine run in
    that draw; the pixels go straight to PIL. (``savefig`` draws a figure with a layout
    engine twice, the first time with rendering disabled only to run the layout, and then
    writes a PNG that would be decoded again here: the same pixels, bit for bit, for about
    a quarter more time.) Every figure's renderer shares ONE mathtext parser, whose cache
    then parses a formula (a log axis's 10^-6, the tau label) once per process instead of
    once per figure: the parse of a formula at a size and dpi is the same, so are the
    pixels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image
    canvas = FigureCanvasAgg(fig)
    fig.dpi = dpi
    fig.set_facecolor("white")
    renderer = canvas.get_renderer()
    if hasattr(renderer, "mathtext_parser"):
        if not _MATHTEXT:
            _MATHTEXT.append(renderer.mathtext_parser)
        renderer.mathtext_parser = _MATHTEXT[0]
    canvas.draw()
    w, h = canvas.get_width_height(physical=True)
    img = Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    plt.close(fig)
    img = img.convert("RGB").quantize(colors=256, method=Image.Quantize.FASTOCTREE)
    out = io.BytesIO()
    img.save(out, format="PNG")
    return out.getvalue()


# -- per case ----------------------------------------------------------------------
def _tau_axis(ax, time_scale: float | None):
    if time_scale:
        top = ax.secondary_xaxis("top", functions=(lambda t: t / time_scale,
                                                   lambda tau: tau * time_scale))
        top.set_xlabel(r"$\tau = t\,\sqrt{k/(mL^2)}$", fontsize=8)
        top.tick_params(labelsize=7)


def time_series(series: dict[str, tuple], title: str, time_scale: float | None = None) -> Figure:
    """q1 .. qN (rad) vs t (s) for every simulator, one panel per link; ``series``: name ->
    (t (n,), q (n, N)), N the same for every simulator."""
    n_links = max((np.shape(q)[1] for _, q in series.values()), default=2)
    fig, axes = _new((6.4, 4.6 if n_links <= 2 else 1.6 + 1.5 * n_links), n_links, 1,
                     sharex=True)
    for name, (t, q) in series.items():
        for j, ax in enumerate(axes[:, 0]):
            ax.plot(t, q[:, j], **_line_kw(name))
    for j, ax in enumerate(axes[:, 0]):
        ax.set_ylabel(f"$q_{{{j + 1}}}$ (rad)")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t (s)")
    _tau_axis(axes[0, 0], time_scale)
    axes[0, 0].set_title(title, fontsize=9)
    _fig_legend(fig, axes[0, 0])
    return fig


def error_vs_time(errors: dict[str, tuple], reference: str, title: str,
                  time_scale: float | None = None) -> Figure:
    """max_j |q_j - q_j,ref| over the links (rad) vs t (s), log axis; name -> (t, err)."""
    fig, axes = _new()
    ax = axes[0, 0]
    positive = [np.asarray(e)[np.asarray(e) > 0] for _, e in errors.values()]
    positive = [p for p in positive if len(p)]
    # lower limit: a decade below the smallest series' 5th percentile (the start, where every
    # error is 0 or round-off, would otherwise stretch the axis over many empty decades)
    bottom = max(1e-16, 0.1 * min(np.percentile(p, 5) for p in positive)) if positive else 1e-16
    for name, (t, err) in errors.items():
        ax.semilogy(t, np.maximum(err, bottom * 1e-3), **_line_kw(name, lw=1.2))
    ax.set_ylim(bottom=bottom)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"angle error vs {reference} (rad)")
    ax.grid(alpha=0.3, which="both")
    _tau_axis(ax, time_scale)
    ax.set_title(title, fontsize=9)
    _tidy_log(ax)
    _fig_legend(fig, ax)
    return fig


def phase_portrait(series: dict[str, tuple], title: str) -> Figure:
    """q_j' (rad/s) vs q_j (rad), one panel per link j = 1 .. N (up to 4 in a row);
    ``series``: name -> (q (n, N), qdot (n, N))."""
    n_links = max((np.shape(q)[1] for q, _ in series.values()), default=2)
    ncols = min(n_links, 4)
    nrows = -(-n_links // ncols)
    fig, axes = _new((6.4, 3.4 * nrows) if n_links <= 2 else (8.0, 2.6 * nrows + 0.8),
                     nrows, ncols)
    for name, (q, qd) in series.items():
        for j in range(n_links):
            axes[j // ncols, j % ncols].plot(q[:, j], qd[:, j], **_line_kw(name, lw=1.0))
    for j in range(nrows * ncols):
        ax = axes[j // ncols, j % ncols]
        if j >= n_links:
            ax.set_visible(False)
            continue
        ax.set_xlabel(f"$q_{{{j + 1}}}$ (rad)")
        ax.set_ylabel(rf"$\dot q_{{{j + 1}}}$ (rad/s)")
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=9)
    _fig_legend(fig, axes)
    return fig


# -- the model ---------------------------------------------------------------------
def _spiral(ax, centre, radius, color):
    th = np.linspace(0.0, 4.5 * np.pi, 200)
    r = radius * (0.25 + 0.75 * th / th[-1])
    ax.plot(centre[0] + r * np.cos(th), centre[1] + r * np.sin(th), color=color, lw=1.0)


def column_drawing(L: float, snapshots: list[tuple[float, tuple, tuple, tuple]],
                   follower_dir, exaggeration: float, title: str, masses=(1.0, 2.0, 1.0)) -> Figure:
    """The column: undeformed (dashed) and deformed snapshots, masses, springs, loads.

    ``snapshots``: (t, A, B, C) node positions (m) already multiplied out by the caller;
    ``follower_dir``: unit vector of F at C (C -> B) in the last snapshot;
    ``masses``: (at A, at B, at C) in units of m.
    """
    fig, axes = _new((4.8, 6.2))
    ax = axes[0, 0]
    ax.set_aspect("equal")
    # ground and base pin
    w = 0.45 * L
    ax.fill_between([-w, w], [-0.12 * L] * 2, [0, 0], color="#dddddd", hatch="////",
                    edgecolor="#888888", lw=0)
    ax.add_patch(Polygon([[0, 0], [-0.09 * L, -0.12 * L], [0.09 * L, -0.12 * L]],
                         closed=True, color="#555555"))
    # undeformed
    ax.plot([0, 0], [0, 2 * L], color="#999999", ls="--", lw=1.2, label="undeformed")
    # deformed snapshots, older fainter
    cmap = matplotlib.colormaps["viridis"]
    n = len(snapshots)
    for i, (t, A, B, C) in enumerate(snapshots):
        c = cmap(0.15 + 0.7 * i / max(n - 1, 1))
        ax.plot([A[0], B[0], C[0]], [A[1], B[1], C[1]], color=c, lw=2.4, solid_capstyle="round",
                label=f"t = {t:.3g} s", zorder=3)
        for P, mass in ((B, masses[1]), (C, masses[2])):
            ax.add_patch(Circle(P, 0.035 * L * np.sqrt(mass), color=c, zorder=4))
    t, A, B, C = snapshots[-1]
    # torsional springs at A (to ground) and B (between the bars)
    _spiral(ax, A, 0.1 * L, "#444444")
    _spiral(ax, B, 0.1 * L, "#444444")
    side = -1.0 if C[0] > 0 else 1.0  # labels on the side away from the deflection
    lab = dict(textcoords="offset points", fontsize=8, ha="left" if side > 0 else "right",
               va="center", zorder=6,
               bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="#bbbbbb", lw=0.5, alpha=0.9),
               arrowprops=dict(arrowstyle="-", color="#888888", lw=0.6))

    def mass(v):
        return "m" if v == 1 else f"{v:g}m"
    ax.annotate("A: pinned base,\nspring k to ground", A, xytext=(side * 34, 10), **lab)
    ax.annotate(f"B: mass {mass(masses[1])},\nspring k between bars", B,
                xytext=(side * 40, 0), **lab)
    ax.annotate(f"C: mass {mass(masses[2])}, free tip", C, xytext=(side * 34, 14), **lab)
    # follower force: pushes at C along C -> B
    d = np.asarray(follower_dir, dtype=float)
    tail = C - 0.5 * L * d
    ax.annotate("", xy=C, xytext=tail,
                arrowprops=dict(arrowstyle="-|>", color="#d62728", lw=2.0, mutation_scale=14))
    ax.annotate("F", tail, xytext=(side * 6, 2), textcoords="offset points", color="#d62728",
                fontsize=10, fontweight="bold", ha="center")
    # extent of everything drawn
    pts = np.array([p for _, A_, B_, C_ in snapshots for p in (A_, B_, C_)] + [tail])
    x_lo, x_hi = min(pts[:, 0].min(), -0.3 * L) - 0.35 * L, max(pts[:, 0].max(), 0.3 * L) + 0.35 * L
    y_hi = max(pts[:, 1].max(), 2 * L) + 0.15 * L
    # gravity, in the emptier upper corner
    gx = x_lo + 0.12 * L if C[0] > 0 else x_hi - 0.12 * L
    ax.annotate("", xy=(gx, y_hi - 0.5 * L), xytext=(gx, y_hi - 0.1 * L),
                arrowprops=dict(arrowstyle="-|>", color="#555555", lw=1.5))
    ax.annotate("g", (gx, y_hi - 0.3 * L), xytext=(5, 0), textcoords="offset points",
                fontsize=9, color="#555555")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-0.15 * L, y_hi)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    sub = "" if exaggeration == 1 else f"\n(deformation drawn x{exaggeration:g})"
    ax.set_title(title + sub, fontsize=9)
    ax.plot([], [], color="#d62728", lw=2, label="follower force F at C, along C→B")
    _fig_legend(fig, ax, ncols=2)
    return fig


# -- truncation study --------------------------------------------------------------
def truncation_vs_amplitude(curves: dict[str, dict], error_bars: dict[str, tuple] | None,
                            ylabel: str, title: str, size=(6.4, 4.2),
                            reference_lines: dict[str, float] | None = None,
                            bar_suffix: str = " vs exact (error bar)") -> Figure:
    """Truncation error vs initial amplitude (log-log) with the fitted slope of each model.

    ``curves``: name -> {"amplitude": [...], "error": [...], "order": fitted or None,
    "predicted": predicted or None}; ``error_bars``: engine -> (amplitude, error), the
    engines' own errors against ``exact`` drawn beside them (labelled with ``bar_suffix``);
    ``reference_lines``: label -> fraction c, the line error = c·a drawn thin grey and
    labelled at its left end (small amplitudes: where the errors are far below it).
    """
    fig, axes = _new(size)
    ax = axes[0, 0]
    a_all = np.concatenate([np.asarray(c["amplitude"], dtype=float) for c in curves.values()])
    for lab, c in (reference_lines or {}).items():
        a = np.array([a_all.min(), a_all.max()])
        ax.loglog(a, c * a, color="#aaaaaa", lw=0.8, ls="-", zorder=1)
        ax.annotate(lab, (a[0], c * a[0]), xytext=(2, 3), textcoords="offset points",
                    ha="left", va="bottom", fontsize=7.5, color="#666666")
    for name, c in curves.items():
        a = np.asarray(c["amplitude"], dtype=float)
        e = np.asarray(c["error"], dtype=float)
        ok = e > 0
        lab = label(name)
        if c.get("order") is not None:
            lab += f": slope {c['order']:.2f}"
            if c.get("predicted") is not None:
                lab += f" (predicted {c['predicted']:g})"
        ax.loglog(a[ok], e[ok], **_line_kw(name, marker=True, label=lab))
    for name, (a, e) in (error_bars or {}).items():
        a, e = np.asarray(a, dtype=float), np.asarray(e, dtype=float)
        ok = e > 0
        ax.loglog(a[ok], e[ok], **_line_kw(name, marker=True, lw=1.0, alpha=0.8,
                                          label=f"{label(name)}{bar_suffix}"))
    ax.set_xlabel("initial amplitude (rad)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    ax.set_title(title, fontsize=9)
    _tidy_log(ax)
    _fig_legend(fig, ax, ncols=2)
    return fig


def backbone_curves(curves: dict[str, tuple], linear_frequencies=(), title: str = "",
                    ylabel: str = "oscillation frequency (rad/s)") -> Figure:
    """Frequency vs amplitude; ``curves``: name -> (amplitude (rad), frequency (rad/s))."""
    fig, axes = _new((6.4, 4.0))
    ax = axes[0, 0]
    for name, (a, w) in curves.items():
        a, w = np.asarray(a, dtype=float), np.asarray(w, dtype=float)
        ok = np.isfinite(a) & np.isfinite(w)
        ax.plot(a[ok], w[ok], **_line_kw(name, marker=True))
    for i, w0 in enumerate(linear_frequencies):
        ax.axhline(w0, color="#555555", lw=0.8, ls=(0, (3, 1, 1, 1)),
                   label="linear eigenfrequency" if i == 0 else None)
    ax.set_xlabel("amplitude (rad)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=9)
    _fig_legend(fig, ax)
    return fig


def error_budget(terms: list[str], values: list[float], total: float | None, xlabel: str,
                 title: str) -> Figure:
    """Horizontal bars: the paper model's error attributed to each truncated term."""
    fig, axes = _new((6.4, 0.9 + 0.45 * (len(terms) + (total is not None))))
    ax = axes[0, 0]
    names = list(terms) + (["total (paper vs exact)"] if total is not None else [])
    vals = list(values) + ([total] if total is not None else [])
    colors = ["#d62728" if v >= 0 else "#1f77b4" for v in values] + (
        ["#000000"] if total is not None else [])
    y = np.arange(len(names))
    ax.barh(y, vals, color=colors, alpha=0.8)
    for yi, v in zip(y, vals):
        ax.annotate(f"{v:.3g}", (v, yi), xytext=(3, 0), textcoords="offset points",
                    va="center", fontsize=7.5)
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    if all(v > 0 for v in vals) and max(vals) > 30 * min(vals):
        ax.set_xscale("log")
    else:
        ax.axvline(0.0, color="#000000", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3, axis="x", which="both")
    ax.set_title(title, fontsize=9)
    return fig


# -- engines: convergence and work-precision -----------------------------------------
_AXIS_LABEL = {"dt": "step dt (s)", "mean_step": "mean step t_end / n_steps (s)",
               "rtol": "relative tolerance rtol (-)"}


def _finished_points(series):
    """(series, its finished points with an error) for every available series that has some
    (``crossval.study_results.WorkPrecisionSeries``)."""
    for s in series:
        pts = [p for p in s.points if p.status == "ok" and p.max_err] if s.available else []
        if pts:
            yield s, pts


def convergence(series, floor: float | None, title: str) -> Figure:
    """Error vs step size (left: dt or mean step, s) and vs tolerance (right: rtol), log-log,
    with each series' fitted and declared order in its label (``WorkPrecisionSeries``)."""
    fig, axes = _new((9.6, 4.0), 1, 2)
    left, right = axes[0, 0], axes[0, 1]
    for s, pts in _finished_points(series):
        p_fit = s.fitted_order
        lab = label(s.name) + (f": order {p_fit:.2f}" if p_fit is not None else "")
        lab += f" (declared {s.declared_order:g} in {s.axis.replace('_', ' ')})"
        err = [p.max_err for p in pts]
        if s.axis in ("dt", "mean_step"):
            left.loglog([getattr(p, s.axis) for p in pts], err, **_line_kw(s.name, marker=True,
                                                                             label=lab))
        if s.setting_name == "rtol":
            ax = right
            kw = _line_kw(s.name, marker=True, label=lab if s.axis == "rtol" else None)
            ax.loglog([p.rtol if p.rtol else p.setting for p in pts], err, **kw)
    for ax, xl in ((left, "step dt or mean step (s)"), (right, "relative tolerance rtol (-)")):
        if floor:
            ax.axhline(floor, color="#000000", lw=0.8, ls=":", label="reference error floor")
        ax.set_xlabel(xl)
        ax.set_ylabel("max angle error vs exact (rad)")
        ax.grid(alpha=0.3, which="both")
        _tidy_log(ax)
    fig.suptitle(title, fontsize=9)
    _fig_legend(fig, axes, ncols=2)
    return fig


def work_precision(series, floor: float | None, title: str) -> Figure:
    """Max error (rad) vs wall-clock time (s), log-log, every engine and integrator
    (``WorkPrecisionSeries``)."""
    fig, axes = _new((6.8, 4.6))
    ax = axes[0, 0]
    for s, pts in _finished_points(series):
        x = [p.wall_time for p in pts]
        y = [p.max_err for p in pts]
        ax.loglog(x, y, **_line_kw(s.name, marker=True))
        for p, xi, yi in ((pts[0], x[0], y[0]), (pts[-1], x[-1], y[-1])):
            ax.annotate(f"{s.setting_name}={p.setting:.0e}", (xi, yi), xytext=(4, 2),
                        textcoords="offset points", fontsize=6.5, color=style(s.name)["color"])
    if floor:
        ax.axhline(floor, color="#000000", lw=0.8, ls=":", label="reference error floor")
    ax.set_xlabel("wall-clock time (s)")
    ax.set_ylabel("max angle error vs exact (rad)")
    ax.grid(alpha=0.3, which="both")
    ax.set_title(title, fontsize=9)
    _tidy_log(ax)
    _fig_legend(fig, ax)
    return fig


# -- linear stability ----------------------------------------------------------------
def frequency_paths(F, frequency, growth_rate, flutter_load: float | None, k_over_L: float,
                    title: str) -> Figure:
    """Linear frequencies Im s (rad/s) and growth rates Re s (1/s) vs F (N); top axis f = FL/k."""
    fig, axes = _new((6.4, 5.0), 2, 1, sharex=True)
    for j, (ax, data, yl) in enumerate(((axes[0, 0], frequency, "frequency Im s (rad/s)"),
                                         (axes[1, 0], growth_rate, "growth rate Re s (1/s)"))):
        for i, ls in enumerate(("-", "--")):
            ax.plot(F, data[:, i], color="#000000", ls=ls, lw=1.5, label=f"mode {i + 1}")
        if flutter_load is not None:
            ax.axvline(flutter_load, color="#d62728", lw=1.2, ls=":",
                       label=f"flutter load {flutter_load:.5g} N")
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    if flutter_load is not None:
        axes[0, 0].annotate("coalescence", (flutter_load, np.nanmax(frequency[:, 0])),
                            xytext=(-70, 10), textcoords="offset points", fontsize=8,
                            color="#d62728", arrowprops=dict(arrowstyle="->", color="#d62728"))
    axes[1, 0].set_xlabel("follower force F (N)")
    top = axes[0, 0].secondary_xaxis("top", functions=(lambda x: x / k_over_L,
                                                       lambda f: f * k_over_L))
    top.set_xlabel("f = FL/k", fontsize=8)
    axes[0, 0].set_title(title, fontsize=9)
    _fig_legend(fig, axes, ncols=3)
    return fig


def stability_map(f_values, gamma_values, codes, boundaries: dict[str, tuple],
                  marker: tuple | None, title: str) -> Figure:
    """Regions (0 stable, 1 flutter, 2 divergence) in the (f, gamma) plane, with the
    boundary curves name -> (f, gamma) overlaid and the default column marked."""
    from matplotlib.colors import ListedColormap
    fig, axes = _new((6.4, 4.6))
    ax = axes[0, 0]
    colors = ["#e8f4e8", "#fbd5b5", "#c6dbef"]
    ax.pcolormesh(f_values, gamma_values, codes, cmap=ListedColormap(colors), vmin=-0.5,
                  vmax=2.5, shading="nearest", rasterized=True)
    for (name, (f, g)), ls in zip(boundaries.items(), ("-", "--", "-.", ":")):
        ax.plot(f, g, color="#000000", ls=ls, lw=1.3, label=name)
    if marker is not None:
        ax.plot(*marker[:2], "o", color="#d62728", ms=6, label=marker[2])
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color=c, label=n) for c, n in zip(colors, ("stable", "flutter", "divergence"))]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=7.5, frameon=False)
    ax.set_xlabel("f = FL/k (-)")
    ax.set_ylabel(r"$\gamma$ = mgL/k (-)")
    ax.set_xlim(np.min(f_values), np.max(f_values))
    ax.set_ylim(np.min(gamma_values), np.max(gamma_values))
    ax.set_title(title, fontsize=9)
    return fig


def legend_figure(names: list[str]) -> Figure:
    """A strip showing the style of every simulator in the report."""
    fig = Figure(figsize=(6.4, 0.3 + 0.22 * ((len(names) + 2) // 3)))
    handles = [Line2D([], [], **_line_kw(n, marker=True)) for n in names]
    fig.legend(handles=handles, loc="center", ncols=3, fontsize=8, frameon=False)
    return fig
