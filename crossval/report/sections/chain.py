"""Report section of the N-link chain and Beck's continuum.

Shown when the suite asked for the ``[chain]`` study (``crossval.studies.chain``); renders
its stored, typed result (``res.studies["chain"]``): the convergence figure (chain, Hermite
FEM and Beck's continuum on one axis), the table of flutter coefficients and error laws, the
engine-cost-vs-N figure when the study timed engines; and the simulators' errors against the
exact N-link equations per chain case (from metrics.csv). Nothing is computed here.
"""

from __future__ import annotations

import base64
import html

from models.column import ColumnParams


def _img(fig, caption: str) -> str:
    from crossval.plots import figure_to_png
    data = base64.b64encode(figure_to_png(fig)).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def chain_cases(res) -> list[tuple[str, ColumnParams]]:
    """(case name, its ColumnParams) of every case with N != 2."""
    out = []
    for rec in res.run.get("cases", []):
        p = (rec.get("resolved") or {}).get("params") or {}
        if p.get("N", 2) != 2:
            out.append((rec["case"], ColumnParams(**p)))
    return out


def _study(res):
    """The stored ``[chain]`` study result (a ``crossval.studies.chain.ChainStudy``) or None."""
    return (getattr(res, "studies", None) or {}).get("chain")


def coefficient_rows(study) -> list[tuple[str, str, str]]:
    """(n, chain p_n, FEM p_n) rows of the table (blank where a series has no such n)."""
    ns = sorted(set(study.chain.ns) | set(study.fem.ns))
    cell = lambda s, n: f"{s.coefficient(n):.10f}" if n in s.ns else ""  # noqa: E731
    return [(str(n), cell(study.chain, n), cell(study.fem, n)) for n in ns]


TITLE = "N-link chains and Beck's continuous column"


def applies(res) -> bool:
    """Whether the suite asked for the ``[chain]`` study (the section is shown only then)."""
    return res.asked("chain")


def section(res) -> str:
    """HTML of the chain section (empty without chain cases)."""
    if not applies(res):
        return ""
    return f'<section id="chain"><h2>{html.escape(TITLE)}</h2>\n{body(res)}\n</section>'


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    cases = chain_cases(res)
    from crossval import plots_chain
    st = _study(res)
    if st is None:
        return '<p class="warn">chain.json is missing: the [chain] study did not finish.</p>'
    ch, fe = st.chain, st.fem
    parts = ["<p class=\"note\">Chain of N bars (l = L_total/N, EI = k l, mass per length 2m/l), "
             "loads as P L_total²/EI; Beck's column from its characteristic equation (B3 of "
             "reference/continuum/beck.py); Hermite-cubic beam elements with the geometric and "
             "the follower-load stiffness (reference/continuum/beam_fem.py).</p>",
             _img(plots_chain.convergence(st), "Flutter coefficient of the chain (vs links) and "
                  "of the beam FEM (vs elements) against Beck's continuum, with the Richardson "
                  "limits; right: errors and fitted laws.")]
    parts.append(
        "<table><tr><th>series</th><th>fitted error law</th><th>predicted</th>"
        "<th>Richardson (orders)</th><th>vs Beck</th></tr>"
        f"<tr><td>chain</td><td>{ch.law.constant:+.4g} N^-{ch.law.order:.4f} "
        f"(N = {ch.law.ns[0]}..{ch.law.ns[-1]})</td>"
        f"<td>-p* N^-1 (effective length L + l/2)</td><td>{ch.extrapolated:.9f} {ch.richardson_orders}</td>"
        f"<td>{(ch.extrapolated - st.beck) / st.beck:+.2e}</td></tr>"
        f"<tr><td>FEM</td><td>{fe.law.constant:+.4g} n^-{fe.law.order:.4f} "
        f"(n = {fe.law.ns[0]}..{fe.law.ns[-1]})</td>"
        f"<td>O(n^-4)</td><td>{fe.extrapolated:.11f} {fe.richardson_orders}</td>"
        f"<td>{(fe.extrapolated - st.beck) / st.beck:+.2e}</td></tr>"
        f"<tr><td>Beck</td><td colspan=\"3\">{st.beck:.12f} (literature 20.05)</td><td></td></tr></table>")
    parts.append("<table><tr><th>n</th><th>chain P L²/EI</th><th>FEM P L²/EI</th></tr>"
                 + "".join(f"<tr><td>{a}</td><td>{b}</td><td>{c}</td></tr>"
                           for a, b, c in coefficient_rows(st))
                 + "</table>")
    sims = sorted({r["a"] for r in res.metrics if r["b"] == "exact"})
    parts.append("<h3>Simulators against the exact N-link equations</h3><table><tr><th>case</th>"
                 "<th>N</th>" + "".join(f"<th>{html.escape(s)}</th>" for s in sims) + "</tr>")
    for name, p in cases:
        vals = [res.metric(name, s, "exact", "max_err") for s in sims]
        parts.append(f"<tr><td>{html.escape(name)}</td><td>{p.N}</td>"
                     + "".join("<td>-</td>" if v is None else f"<td>{v:.2e}</td>" for v in vals) + "</tr>")
    parts.append("</table><p class=\"note\">max |q - q_exact| (rad) over all links and the run.</p>")
    if st.cost is not None:
        parts.append(_img(plots_chain.engine_cost(st.cost), "CPU time per simulated second vs "
                          "number of links (benchmark, load average in the title)."))
    else:
        parts.append('<p class="note">Engine cost vs N: not measured (the [chain] study\'s '
                     '<code>cost_engines</code> is empty).</p>')
    return "\n".join(parts)


def summary_md(res) -> list[str]:
    """Markdown lines of the chain section (empty without chain cases)."""
    if not applies(res):
        return []
    return ["## N-link chains and Beck's column", ""] + markdown(res)


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    st = _study(res)
    if st is None:
        return ["chain.json is missing: the [chain] study did not finish.", ""]
    md = [f"Beck (characteristic equation): {st.beck:.10f}; chain Richardson "
          f"{st.chain.extrapolated:.8f}; FEM Richardson {st.fem.extrapolated:.10f}.", "",
          "| n | chain | FEM |", "|---|---|---|"]
    md += [f"| {a} | {b} | {c} |" for a, b, c in coefficient_rows(st)]
    md.append("")
    return md
