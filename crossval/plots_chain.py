"""Figures of the N-link chain section; numbers from ``reference.continuum.study``
and ``crossval.chain_study``, no computation here."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from crossval.plots import PANEL, label, style


def convergence(study) -> Figure:
    """(a) flutter coefficient P L_total^2/EI vs n: chain (n = links), Hermite FEM (n =
    elements), Beck's continuum and the two Richardson limits, on one axis; (b) |error| vs n
    with the fitted error laws."""
    fig = Figure(figsize=(PANEL[0] * 2, PANEL[1] * 1.55), layout="constrained")
    ax, bx = fig.subplots(1, 2)
    ch, fe = study.chain, study.fem
    ax.axhline(study.beck, color="k", lw=1.6, label=f"Beck (continuum): {study.beck:.7f}")
    ax.semilogx(ch.ns, ch.coefficients, "o-", color="C0", label="N-link chain (n = links)")
    ax.semilogx(fe.ns, fe.coefficients, "s-", color="C3", label="Hermite beam FEM (n = elements)")
    for s, c, m in ((ch, "C0", "*"), (fe, "C3", "P")):
        ax.plot([s.richardson_ns[-1]], [s.extrapolated], m, color=c, ms=12, mfc="none",
                label=f"{s.name} Richardson {s.richardson_orders}: {s.extrapolated:.7f}")
    ax.set_xlabel("n (links or elements)")
    ax.set_ylabel("flutter load P L_total² / EI")
    ax.set_title("(a) flutter coefficient vs discretization")
    _below(ax)
    for s, c, m in ((ch, "C0", "o"), (fe, "C3", "s")):
        err = np.abs(np.array(s.coefficients) - study.beck)
        bx.loglog(s.ns, err, m, color=c, label=f"{s.name}: |p_n - p*|")
        n_fit = np.array(s.law.ns, dtype=float)
        bx.loglog(n_fit, np.abs(s.law(n_fit)), "-", color=c, lw=1.0,
                  label=f"fit {abs(s.law.constant):.3g} n^-{s.law.order:.3f}")
    bx.set_xlabel("n")
    bx.set_ylabel("|error| of P L_total² / EI")
    bx.set_title("(b) error and fitted laws")
    _below(bx)
    return fig


def _below(ax, ncols: int = 1):
    """The axes' legend below it, outside the data."""
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=ncols,
              frameon=False)


def engine_cost(cost: dict) -> Figure:
    """CPU seconds per simulated second vs N for every engine (log-log), with N and N^2 guides."""
    fig = Figure(figsize=(PANEL[0], PANEL[1] * 1.3), layout="constrained")
    ax = fig.subplots()
    ns = np.array(cost["ns"], dtype=float)
    for eng, d in cost["engines"].items():
        st = style(eng)
        y = [r["cpu_per_s"] for r in d["rows"]]
        ax.loglog([r["N"] for r in d["rows"]], y, marker=st.get("marker", "o"), color=st["color"],
                  ls=st.get("ls", "-"), lw=st.get("lw", 1.5),
                  label=f"{label(eng)} (slope {d['exponent']:.2f})")
    ref = min(min(r["cpu_per_s"] for r in d["rows"]) for d in cost["engines"].values())
    for p, ls in ((1, ":"), (2, "--")):
        ax.loglog(ns, ref * (ns / ns[0]) ** p, "k", ls=ls, lw=0.8, label=f"~N^{p}")
    ax.set_xticks(ns, [str(int(n)) for n in ns])
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlabel("N (links)")
    ax.set_ylabel("CPU s per simulated s")
    la = cost.get("load_average_before", [float("nan")])[0]
    ax.set_title(f"engine cost vs chain length (load average {la:.1f})")
    _below(ax, ncols=2)
    return fig
