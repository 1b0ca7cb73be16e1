"""Linear stability: frequency paths vs F and the (f, gamma) stability map."""

from __future__ import annotations

import functools

import numpy as np

from crossval import plots
from crossval.report.data import base_params
from crossval.report.markup import details, esc, figure, fmt
from crossval.results import Results


def render(res: Results) -> str:
    return column_stability_html(base_params(res), _drawn_by())


def _drawn_by() -> tuple:
    """The functions the section's HTML comes from: part of its cache key, so that a caller
    who replaced one (a stand-in plot, a planted error) neither gets nor leaves a cached page."""
    from reference import stability as st
    return (plots.frequency_paths, plots.stability_map, st.undamped_flutter_load,
            st.flutter_boundaries, st.frequency_paths, st.stability_map,
            st.flutter_load_closed_form, st.undamped_report)


@functools.lru_cache(maxsize=8)
def column_stability_html(p, drawn_by: tuple = ()) -> str:
    """The section's HTML for the column ``p`` (F = 0): it depends on ``p`` alone (closed-form
    functions of ``reference.stability``, no stored result), so it is drawn once per column and
    process (the 121 x 81 map and its two figures are most of the section's cost); ``drawn_by``
    (``_drawn_by()``) only keys the cache."""
    from reference import stability as st
    fl = st.undamped_flutter_load(p)
    bounds = st.flutter_boundaries(p)
    F_max = 1.3 * (max(bounds) if bounds else (fl or 5 * p.k / p.L))
    loads = np.linspace(0.0, F_max, 500)
    paths = st.frequency_paths(p, loads)
    figs = [figure(plots.frequency_paths(paths["F"], paths["frequency"], paths["growth_rate"], fl,
                                          p.k / p.L,
                                          f"linear modes, γ = {p.gamma:.3g} (m = {p.m:g} kg, "
                                          f"L = {p.L:g} m, k = {p.k:g} N m/rad)"),
                    "Linear frequencies and growth rates vs the follower force; the two "
                    "frequencies coalesce at the flutter load, where a growth rate turns positive.")]
    f_vals = np.linspace(0.0, 6.0, 121)
    g_vals = np.linspace(0.0, 1.0, 81)
    codes = st.stability_map(p, f_vals, g_vals)
    g_line = np.linspace(0.0, 2.0 / 3.0 - 1e-6, 200)
    f_line = []
    for gm in g_line:
        q = p.with_(g=gm * p.k / (p.m * p.L))
        v = st.flutter_load_closed_form(q)
        f_line.append(np.nan if v is None else v * q.L / q.k)
    marker = None
    if fl is not None:
        marker = (fl * p.L / p.k, p.gamma, f"flutter load of this column (f = {fl * p.L / p.k:.4g})")
    figs.append(figure(plots.stability_map(f_vals, g_vals, codes,
                                            {"flutter boundary, closed form (S2)":
                                             (np.array(f_line), g_line)},
                                            marker, "stability of the straight column"),
                        "Regions of the (f, γ) plane from the eigenvalues of the linearization, "
                        "with the closed-form flutter boundary (S2) drawn over them."))
    rep = st.undamped_report(p.with_(F=0.0))
    facts = (f"Flutter load {fmt(fl)} N (f = {fmt(fl * p.L / p.k if fl else None)}), closed form "
             f"{fmt(rep['flutter_load_closed_form'])} N; divergence load "
             f"{fmt(rep['divergence_load'])} N; Ziegler's load of the weightless column "
             f"{fmt(rep['ziegler_flutter_load_g0'])} N; linear frequencies at F = 0: "
             + ", ".join(fmt(w) for w in rep["frequencies"]) + " rad/s.")
    return (f"<p>{esc(facts)}</p>"
            + details("Frequencies and growth rates vs the load, and the (f, γ) stability map",
                      f'<div class="figs">{"".join(figs)}</div>'))
