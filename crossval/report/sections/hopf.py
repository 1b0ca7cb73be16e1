"""Report sections of the Hopf normal form and of chaos beyond flutter (render only).

Shown when the suite asked for ``[hopf_maps]`` / ``[lyapunov]`` (``crossval.studies.hopf``);
they render the stored, typed results (``res.studies[...]``) and compute nothing.
"""

from __future__ import annotations

from crossval.report.markup import esc, figure

TITLE_MAPS = "Where the Hopf bifurcation is subcritical"
TITLE_LYAPUNOV = "Chaos beyond flutter: the largest Lyapunov exponent"


def _study(res, kind):
    return (getattr(res, "studies", None) or {}).get(kind)


def applies_maps(res) -> bool:
    return res.asked("hopf_maps")


def applies_lyapunov(res) -> bool:
    return res.asked("lyapunov")


def _table(header, rows) -> str:
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f'<div class="scroll" style="overflow-x:auto"><table><tr>{head}</tr>{body}</table></div>'


def _map_rows(st):
    return [(m.plane, f"{m.gamma:g}", c["subcritical"], c["supercritical"], c["no_flutter"],
             f"{m.extremes().get('max', {}).get('l1', float('nan')):+.3e}")
            for m in st.maps for c in (m.counts(),)]


def body_maps(res) -> str:
    st = _study(res, "hopf_maps")
    if st is None:
        return '<p class="note">The [hopf_maps] study was asked for but has no stored result.</p>'
    from crossval.plots_hopf import maps_figure
    parts = ["<p>The first Lyapunov coefficient l1 of the damped flutter point (reference/hopf.py, "
             "r' = sigma r + l1 r^3 with r the amplitude of q2; l1 T of the unit column) on "
             f"{st.n} x {st.n} cells per map: l1 &gt; 0 is a subcritical Hopf point, an unstable "
             "cycle below the flutter load.</p>"]
    parts.append(_table(("plane", "gamma", "subcritical", "supercritical", "no flutter load",
                         "largest l1 T"), _map_rows(st)))
    for plane in dict.fromkeys(m.plane for m in st.maps):
        parts.append(figure(maps_figure(st, plane), f"l1 and sign(l1) over the {plane} plane"))
    return "\n".join(parts)


def markdown_maps(res) -> list[str]:
    st = _study(res, "hopf_maps") if applies_maps(res) else None
    if st is None:
        return []
    lines = ["## " + TITLE_MAPS, "", "| plane | gamma | subcritical | supercritical | no flutter |",
             "|---|---|---|---|---|"]
    lines += [f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} |" for r in _map_rows(st)]
    return lines


def body_lyapunov(res) -> str:
    st = _study(res, "lyapunov")
    if st is None:
        return '<p class="note">The [lyapunov] study was asked for but has no stored result.</p>'
    from crossval.plots_lyapunov import convergence_figure, exponents_figure, sections_figure
    rows = [(e.model, f"{e.load_ratio:g}",
             "-" if e.lambda_max is None else f"{e.lambda_max:+.4f}",
             "-" if e.error is None else f"{e.error:.4f}", e.status) for e in st.estimates]
    return "\n".join([
        "<p>Two-trajectory renormalisation (reference/lyapunov.py) over "
        f"{st.config.t_end:g} s; the error is the spread of lambda(t) over the run's second "
        "half. ~0 on a torus (lambda(t) ~ ln t / t), positive on a chaotic orbit.</p>",
        _table(("model", "F / F_fl", "lambda_max (1/s)", "error (1/s)", "status"), rows),
        figure(exponents_figure(st), "largest Lyapunov exponent against the load"),
        figure(convergence_figure(st), "lambda(t) of exact at every load")]
        + ([figure(sections_figure(st.sections), "Poincare sections (q2, q2') at the upward "
                   "crossings q1 = 0 of one orbit per load: a closed curve on a torus, a "
                   "scattered cloud on a chaotic orbit")] if st.sections else []))


def markdown_lyapunov(res) -> list[str]:
    st = _study(res, "lyapunov") if applies_lyapunov(res) else None
    if st is None:
        return []
    return ["## " + TITLE_LYAPUNOV, "", "```", st.table(), "```"]
