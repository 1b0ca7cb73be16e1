"""Report section: each engine's own stability boundary (render only).

Shown when the suite asked for the ``[boundaries]`` study (``crossval.boundaries.study``,
registered in ``crossval.studies.registry``); renders its stored, typed result
(``res.studies["boundaries"]``), computes nothing. Holds the figure |dF/F_fl| vs dt per
engine and integrator with the
predicted laws, and the table "engine, integrator, default step, flutter load, shift from
exact, order, sign" (``crossval.boundaries.table``), plus the paradox and chain rows.
"""

from __future__ import annotations

from crossval.report.markup import esc, figure

TITLE = "Each engine's own stability boundary"


def _study(res):
    """The stored ``[boundaries]`` result (a ``BoundariesStudy``) or None."""
    return (getattr(res, "studies", None) or {}).get("boundaries")


def applies(res) -> bool:
    return res.asked("boundaries")


def _table(header, rows) -> str:
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f'<div class="scroll" style="overflow-x:auto"><table><tr>{head}</tr>{body}</table></div>'


def body(res) -> str:
    st = _study(res)
    if st is None:
        return '<p class="note">The [boundaries] study was asked for but has no stored result.</p>'
    from crossval.boundaries import plots, table
    parts = ["<p>The numerical flutter load of every engine and integrator: where the linear "
             "map of its own steps about the upright column (central differences of its runs) "
             "loses stability, beside the prediction from the linear step map of the "
             "integrator it claims (crossval/boundaries/predictions.py, P1-P5).</p>"]
    if st.ladders:
        parts.append(figure(plots.figure(st), "|F_num - F_fl| / F_fl against the step, per "
                            "engine and integrator (markers: measured; hollow: below the "
                            "resolution, predicted 0; lines: the predicted leading law c dt^p)"))
    if st.defaults:
        parts.append(_table(table.HEADER, table.rows(st)))
    for line in table.departures(st):
        parts.append(f'<p class="note">{esc(line)}</p>')
    if st.paradox:
        rows = [(p.engine, p.integrator or "-", "adaptive" if p.dt is None else f"dt {p.dt:g}",
                 ", ".join(f"{s:+.2e}" for s in p.shifts), f"{p.limit:.8g}",
                 f"{p.exact_limit:.8g}", f"{p.limit_shift:+.2e}") for p in st.paradox]
        parts.append("<h3>The paradox as each engine sees it (beta = 1, g = 0)</h3>")
        parts.append(_table(("engine", "integrator", "step", "shift at zeta = "
                             + ", ".join(f"{z:g}" for z in st.paradox[0].zetas),
                             "limit zeta -> 0 (N)", "41/28 k/L (N)", "limit shift"), rows))
    if st.chains:
        rows = [(c.engine, c.integrator or "-", str(c.params.get("N")), f"{c.coefficient:.10g}",
                 f"{c.exact_coefficient:.10g}", f"{c.shift:+.2e}") for c in st.chains]
        parts.append("<h3>Chains: flutter coefficient P L_total^2 / EI at the default step</h3>")
        parts.append(_table(("engine", "integrator", "N", "P L^2/EI (engine)", "linear analysis",
                             "shift"), rows))
    if st.skipped:
        parts.append("<p>" + "; ".join(f"{esc(k)}: skipped ({esc(v)})"
                                       for k, v in st.skipped.items()) + "</p>")
    return "\n".join(parts)


def markdown(res) -> list[str]:
    st = _study(res) if applies(res) else None
    if st is None:
        return []
    from crossval.boundaries.table import table_markdown
    return ["## " + TITLE, "", table_markdown(st)]
