"""The boundaries figure: |dF/F_fl| against dt per engine and integrator, log axes, with the
predicted leading law c dt^p drawn (plotting only; the numbers come from the study)."""

from __future__ import annotations

import numpy as np

from crossval.boundaries.ladder import DEPARTURE_CAUSES, RESOLUTION_NEWTON, RESOLUTION_ROUNDOFF

#: marker per engine, colour per integrator (a ladder is engine x integrator)
MARKERS = {"mujoco": "D", "pybullet": "o", "exudyn": "^", "pinocchio": "s"}
COLOURS = {"RK4": "#7b4173", "Euler": "#e6550d", "implicit": "#31a354",
           "implicitfast": "#3182bd", None: "#636363"}


def figure(study):
    """Two panels (undamped default column; damped zeta = 0.01, g = 0): measured |shift| as
    markers (hollow at the resolution floor where the shift is below it), predicted law as a
    line. A matplotlib Figure (no pyplot state)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.4), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, case in zip(axes, ("undamped", "damped")):
        for L in (x for x in study.ladders if x.case == case):
            dts = np.array([r.dt for r in L.rungs])
            sh = np.array([r.shift for r in L.rungs])
            col = COLOURS.get(L.integrator, "#636363")
            mk = MARKERS.get(L.engine, "x")
            lab = f"{L.engine} {L.integrator or ''}".strip()
            ok = np.abs(sh) > L.resolution
            order = "none" if L.fitted_order is None else f"{L.fitted_order:.2f}"
            cause = DEPARTURE_CAUSES.get((L.engine, L.integrator, L.case))
            if ok.any():
                what = (f"departs from {L.scheme} (Newton tolerance)" if cause else
                        f"order {order} (predicted {L.predicted_order:g})"
                        if L.predicted_order else f"order {order}")
                ax.plot(dts[ok], np.abs(sh[ok]), mk, color=col, ms=6, mfc=col,
                        label=f"{lab}: {what}" + (" sign %+d" % L.sign if L.sign else ""))
            if (~ok).any():
                ax.plot(dts[~ok], np.maximum(np.abs(sh[~ok]), 1e-16), mk, color=col, ms=6,
                        mfc="none", label=f"{lab}: |shift| < {L.resolution:.0e} (predicted 0)")
            if L.predicted_order and L.predicted_coefficient:
                h = np.geomspace(dts.min() * 0.8, dts.max() * 1.2, 20)
                ax.plot(h, abs(L.predicted_coefficient) * h**L.predicted_order, "-", color=col,
                        lw=0.9, alpha=0.7)
        for res, txt in ((RESOLUTION_ROUNDOFF, "resolution (round-off)"),
                         (RESOLUTION_NEWTON, "resolution (Newton-resolved step)")):
            ax.axhline(res, color="#999999", lw=0.7, ls="--")
            ax.annotate(txt, (0.01, res), xycoords=("axes fraction", "data"), fontsize=6,
                        color="#777777", va="bottom")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("step dt (s)")
        ax.set_ylabel("|F_num - F_fl| / F_fl")
        ax.set_title({"undamped": "undamped (g = 9.81): lines = predicted c dt^p",
                      "damped": "zeta = 0.01 at A and B, g = 0"}[case], fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=6.5, loc="best")
    return fig

