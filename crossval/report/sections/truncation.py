"""Truncation study: per column variant, amplitude sweep, backbone curves, error budget,
validity amplitudes (from the typed ``TruncationStudy``)."""

from __future__ import annotations

from crossval import plots
from crossval.report.data import nan_list, suite_engine_errors, variant_label, variants
from crossval.report.markup import details, esc, figure, fmt, num_td, order_text, scroll
from crossval.results import Results


def render(res: Results) -> str:
    trunc = res.truncation
    if not trunc:
        return ('<p class="warn">truncation.json is missing from this results directory: the '
                "truncation study (amplitude sweep, backbone curves, error budget) was not run.</p>")
    return _render_study(trunc, res)


def _sweep_figure(v, res: Results, vlabel: str, title: str, notes: list[str]) -> list[str]:
    sweep = v.amplitude_sweep
    if not sweep.amplitudes or not sweep.models:
        return []
    curves = {m: {"amplitude": sweep.amplitudes, "error": nan_list(d.max_err),
                  "order": d.fitted_order, "predicted": d.predicted_order}
              for m, d in sweep.models.items()}
    fig = figure(plots.truncation_vs_amplitude(
        curves, suite_engine_errors(res, v), "max angle error vs exact (rad)", title),
        f"{vlabel}: truncation error of each model against the exact equations vs initial "
        f"amplitude a (q0 = a·{tuple(sweep.shape)}, {fmt(sweep.t_end)} s), "
        "log-log, with the slope fitted on the small-amplitude range; engines' own errors "
        "in the suite's cases on this column drawn beside them.")
    rule = next((d.rule for d in sweep.models.values() if d.rule), "")
    if rule:
        notes.append(f"Order fit range: {rule}.")
    return [fig]


def _backbone_figure(v, vlabel: str, title: str, notes: list[str]) -> list[str]:
    bb = v.backbone
    if not bb.simulators:
        return []
    curves = {n: (nan_list(d.amplitude_measured), nan_list(d.frequency)) for n, d in bb.simulators.items()}
    fig = figure(plots.backbone_curves(curves, bb.linear_frequencies[:1], title),
                  f"{vlabel}: backbone curves, frequency of q1 vs its measured "
                  "amplitude, every model and engine, started on the lower linear mode.")
    errs = [f"{n} at a = {fmt(a)}: {m}" for n, d in bb.simulators.items()
            for a, st, m in zip(d.amplitudes, d.status, d.message) if st == "error"]
    if errs:
        notes.append("Backbone runs that raised: " + "; ".join(errs) + ".")
    return [fig]


#: columns of the error-budget table: (heading, BudgetTerm field)
BUDGET_COLUMNS = (("share", "share"), ("max error with it restored (rad)", "max_err_restored"),
                   ("reduction of max error (rad)", "reduction"),
                   ("effect on the motion, max (rad)", "effect_max"))


def _budget_parts(v, vlabel: str, title: str, notes: list[str]) -> tuple[list[str], str]:
    """(figures, table) of the variant's error budget."""
    budget = v.error_budget
    terms = budget.terms
    if not terms:
        return [], ""
    names = [t for t, d in terms.items() if d.share is not None]
    shares = [terms[t].share for t in names]
    for value, lab in ((budget.remainder_share, "interaction remainder"),
                       (budget.all_restored_share, "all terms restored (integration error)")):
        if value is not None:
            names.append(lab)
            shares.append(value)
    figs = []
    if names:
        figs.append(figure(plots.error_budget(
            names, shares, None, "share of the paper model's error (-)",
            f"{title}, a = {fmt(budget.amplitude)} rad"),
            f"{vlabel}: error budget. Share of the paper model's error "
            f"(max {fmt(budget.paper_max_err)} rad) carried by each truncated "
            "term, found by restoring that exact term in turn. " + budget.share_definition))
    cols = [(lab, f) for lab, f in BUDGET_COLUMNS
            if any(getattr(d, f) is not None for d in terms.values())]
    rows = "".join(
        f"<tr><td>{esc(t)}</td><td style=\"text-align:left;white-space:normal\">"
        f"{esc(d.description)}</td>" + "".join(num_td(getattr(d, f)) for _, f in cols)
        + "</tr>" for t, d in terms.items())
    head = "".join(f"<th>{esc(lab)}</th>" for lab, _ in cols)
    table = scroll('<table class="budget"><thead><tr><th>term</th>'
                    f"<th>what is restored</th>{head}</tr></thead><tbody>{rows}"
                    "</tbody></table>")
    notes.append(f"Error budget at a = {fmt(budget.amplitude)} rad: paper error "
                 f"{fmt(budget.paper_max_err)} rad; with all four terms restored "
                 f"{fmt(budget.all_restored_max_err)} rad.")
    return figs, table


def _render_study(trunc, res: Results) -> str:
    """Per column variant: amplitude sweep, backbone curves, error budget, validity."""
    parts = []
    vs = variants(trunc)
    if not vs:
        return ('<p class="warn">truncation.json holds no column variants this report can '
                "draw.</p>")
    for v in vs:
        vlabel = variant_label(v)
        dim = v.dimensionless
        title = f"{v.name}: f = {fmt(dim.get('f'))}, γ = {fmt(dim.get('gamma'))}"
        notes: list[str] = []
        figs = _sweep_figure(v, res, vlabel, title, notes)
        figs += _backbone_figure(v, vlabel, title, notes)
        budget_figs, table = _budget_parts(v, vlabel, title, notes)
        figs += budget_figs
        if v.validity.results:
            notes.append("Validity amplitudes of the paper model: " + "; ".join(
                f"{100 * r.threshold:g} %: "
                + (f"a = {fmt(r.amplitude)} rad" if r.amplitude is not None
                   else f"not found ({r.reason or ''})") for r in v.validity.results) + ".")
        inner = ("".join(f'<p class="note">{esc(n)}</p>' for n in notes)
                 + '<div class="figs">' + "".join(figs) + "</div>" + table)
        parts.append(details(_variant_summary(v), inner))
    return ('<p class="note">Per column variant: the error of each model against the exact '
            "equations vs the initial amplitude, the backbone curves, the error budget by "
            "truncated term and the validity amplitudes.</p>" + "".join(parts))


def _variant_summary(v) -> str:
    """One line: the variant by its parameters, the paper model's order and validity."""
    from crossval.report.sections.answer import variant_words
    bits = [f"<strong>{esc(variant_words(v))}</strong>"]
    d = v.amplitude_sweep.models.get("paper")
    if d is not None and d.fitted_order is not None:
        bits.append(f"Eq. (41) error ∝ a<sup>{order_text(d.fitted_order)}</sup>")
    for r in v.validity.results:
        bits.append(f"{100 * r.threshold:g} % of a at a = {fmt(r.amplitude)} rad"
                    if r.amplitude is not None else
                    f"below {100 * r.threshold:g} % for a ≤ {fmt(v.validity.a_max)} rad")
    return " · ".join(bits)
