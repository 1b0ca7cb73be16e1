"""Figures of the Lyapunov study (``crossval.lyapunov_study``); plotting only."""

from __future__ import annotations


def exponents_figure(res):
    """lambda_max vs load, one line per model, error bars = the convergence spread."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for m in res.config.models:
        es = [e for e in res.estimates if e.model == m and e.lambda_max is not None]
        ax.errorbar([e.load_ratio for e in es], [e.lambda_max for e in es],
                    yerr=[e.error for e in es], marker="o", capsize=3, label=m)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("F / F_fl")
    ax.set_ylabel("largest Lyapunov exponent (1/s)")
    ax.set_title(f"undamped column, q0 = ({res.config.a0:g}, {res.config.a0:g}) rad, "
                 f"t_end = {res.config.t_end:g} s", fontsize=9)
    ax.legend()
    fig.tight_layout()
    return fig


def convergence_figure(res):
    """lambda(t) of exact at every load (log time axis)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for e in res.estimates:
        if e.model == "exact" and e.lambda_max is not None:
            ax.plot(e.curve_t, e.curve_lambda, label=f"{e.load_ratio:g} F_fl")
    ax.set_xscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("lambda(t) (1/s), exact")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def sections_figure(sections):
    """Poincare sections (q2, q2') at q1 = 0 upwards, one panel per load (``PoincareSection``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sections), figsize=(4.5 * len(sections), 4), squeeze=False)
    for ax, sec in zip(axes[0], sections):
        ax.plot(sec.q2, sec.q2dot, ".", ms=1.5)
        ax.set_xlabel("q2 (rad)")
        ax.set_ylabel("q2' (rad/s)")
        ax.set_title(f"{sec.model}, {sec.load_ratio:g} F_fl: {len(sec.q2)} crossings q1 = 0, "
                     "q1' > 0", fontsize=9)
    fig.tight_layout()
    return fig
