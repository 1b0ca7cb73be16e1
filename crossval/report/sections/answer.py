"""The first screen: the answer in plain words, one figure, and the headline figures in a
table just below.

Four statements, each one or two sentences with its number and unit, for a reader who has
not read the code: what is wrong with Eq. (41) and how much it matters, up to which
amplitude it holds, how far each engine can be trusted, what happens past flutter. Every
number is read from the stored studies (``crossval.results.Results``; the post-flutter
study from the reports folder beside the results) or from the closed-form linear stability;
a statement whose study is missing says so instead.

Names explain themselves: a column variant is written by its parameters ("with self-weight,
γ = 0.098, F = 0.5 F_fl"), an engine by its label, never by an internal case id.
"""

from __future__ import annotations

import math
import re

from crossval import plots
from crossval.report.data import (base_params, checks, checks_sentence, engine_setting,
                                  engine_agreement,
                                  nan_list, suite_engine_errors, variants)
from crossval.report.markup import esc, fmt, order_text, png_img, table_block
from crossval.results import Results

#: dpi of the first screen's figure (sharper than the others: it is the one read first)
FIGURE_DPI = 100
#: an engine "resolves" the paper model's error when its own worst error is at least this
#: many times smaller (two decimal digits of margin)
RESOLVE_FACTOR = 100.0


def deg(rad: float) -> str:
    """An angle in degrees, for the reader's feel of the size (``5.0°``)."""
    return f"{math.degrees(rad):.1f}°"


def sig(value: float | None) -> str:
    """Two significant digits, for prose (``2.2e-3``, ``0.087``); the tables keep four."""
    if value is None or not math.isfinite(value):
        return "n/a"
    if value != 0 and (abs(value) < 1e-2 or abs(value) >= 1e4):
        mant, exp = f"{value:.1e}".split("e")
        return f"{mant}e{int(exp)}"
    return f"{value:.2g}"


def power(p) -> str:
    """'a<sup>3.00</sup>' (HTML; plain text in summary.md via ``plain``)."""
    return f"a<sup>{order_text(p)}</sup>"


def plain(html_text: str) -> str:
    """The HTML of a statement as Markdown text: superscripts as ^, tags dropped."""
    return re.sub(r"<[^>]+>", "", html_text.replace("<sup>", "^"))


def variant_words(v) -> str:
    """A column variant by its parameters: 'with self-weight (γ = 0.0981), F = 0.5 F_fl'."""
    gamma = v.dimensionless.get("gamma")
    g = (f"with self-weight (γ = mgL/k = {fmt(gamma)})" if v.gravity
         else "without self-weight")
    return f"{g}, F = {fmt(v.load_fraction)} F_fl"


def _variant(res: Results, gravity: bool):
    return next((v for v in variants(res.truncation) if v.gravity == gravity), None)


def _order(v, model: str):
    d = v.amplitude_sweep.models.get(model) if v is not None else None
    return d.fitted_order if d is not None else None


def eq41_statement(res: Results) -> str:
    """What is wrong with Eq. (41) and how much it matters (HTML)."""
    vg, v0 = _variant(res, True), _variant(res, False)
    if vg is None or _order(vg, "paper") is None:
        return ("The truncation study is missing from these results: nothing can be said "
                "here about the error of Eq. (41).")
    budget = vg.error_budget
    shares = {t: d for t, d in budget.terms.items() if d.share is not None}
    text = ""
    if shares:
        term, d = max(shares.items(), key=lambda kv: abs(kv[1].share))
        text = _blame(term, d.description, d.share)
    text += (f"With self-weight the error grows like {power(_order(vg, 'paper'))} with the "
             "initial amplitude a")
    if _order(vg, "consistent") is not None:
        text += f" (a consistent cubic model: {power(_order(vg, 'consistent'))})"
    if v0 is not None and _order(v0, "paper") is not None:
        text += f", without self-weight like {power(_order(v0, 'paper'))}"
    rel = ("" if budget.paper_rel_err is None
           else f", {100 * budget.paper_rel_err:.2g} % of the swing,")
    return (text + f"; at a = {sig(budget.amplitude)} rad ({deg(budget.amplitude)}) Eq. (41) is "
            f"{sig(budget.paper_max_err)} rad off{rel} within {fmt(budget.t_end)} s.")


_INSTEAD = re.compile(r"^(?P<what>[^:]+):\s*(?P<exact>.+?) instead of (?P<printed>.+?)"
                      r"(?:\s*\((?P<eq>Eq\.?[^)]*)\))?$")


def _blame(term: str, description: str, share: float) -> str:
    """'Its error comes from the self-weight torques: Eq. (40) has (3 q1, q2) where the exact
    mechanics has (3 sin q1, sin q2); restoring them alone removes 100 % of it.' (HTML)"""
    m = _INSTEAD.match(description.strip())
    removes = f"removes {100 * share:.0f} % of the error"
    if m is None:
        return (f"Its error comes from its {esc(term)} term ({esc(description)}): restoring "
                f"the exact one alone {removes}. ")
    eq = m.group("eq")
    where = f"{eq.replace('Eq. ', 'Eq. (')})" if eq and "(" not in eq else (eq or "it")
    return (f"Its error comes from the {esc(m.group('what'))}: {esc(where)} has "
            f"{esc(m.group('printed'))} where the exact mechanics has {esc(m.group('exact'))}; "
            f"restoring them alone {removes}. ")


def validity_statement(res: Results) -> str:
    """Up to which amplitude Eq. (41) holds (HTML)."""
    parts = []
    for v in variants(res.truncation):
        found = [(r.threshold, r.amplitude) for r in v.validity.results if r.amplitude is not None]
        missing = [r.threshold for r in v.validity.results if r.amplitude is None]
        if not found and not missing:
            continue
        bits = [(f"below {100 * thr:g} % of the amplitude up to a = {sig(a)} rad ({deg(a)})"
                 if i == 0 else f"below {100 * thr:g} % up to a = {sig(a)} rad ({deg(a)})")
                for i, (thr, a) in enumerate(found)]
        if missing:
            bits.append("below " + " and ".join(f"{100 * t:g} %" for t in missing)
                        + f" over the whole range tried (a ≤ {sig(v.validity.a_max)} rad)")
        parts.append(f"{esc(variant_words(v))}: " + " and ".join(bits))
    if not parts:
        return "The validity study is missing from these results."
    return "Eq. (41)'s error stays " + "; ".join(parts) + "."


def _worst_engines(res: Results) -> list[tuple[str, float, str]]:
    """(engine, worst max error vs exact over the cases that ended ok (rad), setting)."""
    settings = {c.get("case"): c.get("simulators") or {} for c in res.run.get("cases", [])}
    out = []
    for ag in engine_agreement(res):
        worst = ag["by_status"].get("ok")
        if worst is None:
            continue
        value, case = worst
        sim = settings.get(case, {}).get(ag["engine"], {})
        setting = engine_setting(ag["engine"], sim.get("settings") or {}).lstrip(", ")
        out.append((ag["engine"], value, setting))
    return sorted(out, key=lambda r: r[1])


def engines_statement(res: Results) -> str:
    """How far each engine can be trusted (HTML)."""
    worst = _worst_engines(res)
    if not worst and postflutter_facts(res) is not None:
        bars = res.studies["postflutter"].engine_error_bars
        within = ", ".join(f"{n} {c.within_bar} of {c.compared}" for n, c in bars.items())
        return ("No engine ran against the exact equations in the suite's cases. In the "
                "post-flutter study's long runs against exact, the runs within the engine's "
                "own error bar: " + esc(within or "no engine ran") + " (section below).")
    if not worst:
        return "No engine ran against the exact equations in these results."
    n_ok = sum(1 for c in res.cases if c.get("status") == "ok")
    listed = ", ".join(f"{esc(plots.label(e))} {sig(v)} rad" for e, v, _ in worst)
    text = (f"Worst angle error against the exact equations over the {n_ok} cases below "
            f"flutter: {listed}.")
    vg = _variant(res, True)
    if vg is not None:
        paper = vg.error_budget.paper_max_err
        bad = [(e, s) for e, v, s in worst if v * RESOLVE_FACTOR > paper]
        if len(bad) < len(worst):
            who = ("every engine" if not bad else "every engine but "
                   + ", ".join(f"{esc(plots.label(e))}" + (f" (at {esc(s)})" if s else "")
                               for e, s in bad))
            text += (f" So {who} resolves Eq. (41)'s {sig(paper)} rad error at "
                     f"a = {sig(vg.error_budget.amplitude)} rad with a {RESOLVE_FACTOR:g}× margin.")
    return text


def postflutter_facts(res: Results) -> dict | None:
    """The post-flutter study's headline numbers, when the suite asked for it and it is
    stored (``res.studies["postflutter"]``, as the post-flutter section reads it); None
    otherwise."""
    if not res.asked("postflutter") or res.studies["postflutter"] is None:
        return None
    s = res.studies["postflutter"]
    exps = {k: v.slope for k, v in s.exponents.items() if k.startswith("exact")}
    paper = {k: v.rel_err_q1 for k, v in s.amplitude_errors.items()
             if k.startswith("paper g=9.81")}
    return {"sets": len(s.attracting),
            "attracting": sum(1 for v in s.attracting.values() if v.attracting),
            "exponents": exps, "paper_rel_err": paper}


def growth_rates(res: Results) -> list[tuple[float, float, float]]:
    """(F/F_fl, measured, linear growth rate (1/s)) of the suite's flutter cases."""
    from crossval.results import to_float
    out = []
    for c in res.cases:
        lr, gm, gl = (to_float(c.get(k)) for k in ("load_ratio", "growth_rate_measured",
                                                    "growth_rate_linear"))
        if c.get("status") == "flutter" and all(math.isfinite(v) for v in (lr, gm, gl)) and gl:
            out.append((lr, gm, gl))
    return sorted(out)


def postflutter_statement(res: Results) -> str:
    """What happens past flutter: the long runs of the post-flutter study when the suite has
    it, else the growth of the suite's flutter cases against the linear eigenvalue."""
    from reference import stability as st
    p = base_params(res)
    fl = st.undamped_flutter_load(p)
    head = (f"Past the flutter load F_fl = {fmt(fl)} N (f = FL/k = {fmt(fl * p.L / p.k)})"
            if fl else "Past the flutter load")
    facts = postflutter_facts(res)
    if facts is None:
        rates = growth_rates(res)
        if not rates:
            return (head + ": this suite has no case beyond it; the long runs past flutter are "
                    "the post-flutter study's.")
        lr, gm, gl = max(rates, key=lambda r: abs(r[1] / r[2] - 1))
        cases = "flutter case" if len(rates) == 1 else f"{len(rates)} flutter cases"
        return (head + f" the straight column flutters: in the suite's {cases} "
                f"the oscillation grows at the linear eigenvalue's rate to within "
                f"{100 * abs(gm / gl - 1):.2g} % (worst: {fmt(gm)} /s measured, {fmt(gl)} /s "
                f"linear at F = {fmt(lr)} F_fl). This suite follows only that growth; the "
                "bounded motion it ends in is the post-flutter study's.")
    text = (head + " the undamped column has no limit cycle: it swings with a bounded, modulated "
            f"amplitude that keeps coming back to its start ({facts['attracting']} of "
            f"{facts['sets']} load and amplitude sets attracting)")
    if facts["exponents"]:
        lo, hi = min(facts["exponents"].values()), max(facts["exponents"].values())
        text += (f", its peak growing like (F/F_fl − 1)<sup>p</sup> with p = {lo:.2f}–{hi:.2f} "
                 "over 1.01–1.2 F_fl")
    text += "."
    if facts["paper_rel_err"]:
        errs = list(facts["paper_rel_err"].values())
        lo, hi = 100 * min(errs), 100 * max(errs)
        text += (f" With self-weight Eq. (41) overestimates that amplitude by {lo:.1f}–{hi:.1f} %."
                 if lo > 0 else f" With self-weight Eq. (41) gets that amplitude {lo:+.1f} … "
                 f"{hi:+.1f} % wrong.")
    return text


def chain_statement(res: Results) -> str | None:
    """How far the two-bar column is from Beck's continuous one (the ``[chain]`` study)."""
    st = (res.studies or {}).get("chain")
    if st is None:
        return None
    ch = st.chain
    p2 = ch.coefficient(2) if 2 in ch.ns else None
    text = (f"The N-link chain's flutter load P L²/EI rises with the number of links N towards "
            f"Beck's continuous column, {fmt(st.beck)}: {fmt(ch.coefficients[0])} at "
            f"N = {ch.ns[0]}, {fmt(ch.coefficients[-1])} at N = {ch.ns[-1]}, extrapolated "
            f"{fmt(ch.extrapolated)}")
    if p2 is not None:
        text += (f"; the paper's two-bar column (N = 2) sits {100 * (1 - p2 / st.beck):.0f} % "
                 "below the continuous column's flutter load")
    return text + "."


def statements(res: Results) -> list[tuple[str, str]]:
    """(question, answer) of the first screen, each only when the suite has what it rests on;
    failed checks, when there are any, last."""
    out = []
    if res.asked("truncation") or res.truncation is not None:
        out += [("What is wrong with Eq. (41)", eq41_statement(res)),
                ("Up to which amplitude it holds", validity_statement(res))]
    chain = chain_statement(res)
    if chain:
        out.append(("The column as a chain of N links", chain))
    out += [("How far each engine can be trusted", engines_statement(res)),
            ("Past flutter", postflutter_statement(res))]
    sentence, cls = checks_sentence(res)
    if cls == "fail":
        out.append(("Failed checks", f'<span class="fail">{esc(sentence)}</span>'))
    return out


def _figure(res: Results) -> str:
    """The one figure: Eq. (41)'s error against the exact mechanics vs amplitude (with
    self-weight), beside the consistent cubic, the linear model and the engines' own errors."""
    v = _variant(res, True) or next(iter(variants(res.truncation)), None)
    if v is None or not v.amplitude_sweep.models:
        return _chain_figure(res)
    sw = v.amplitude_sweep
    curves = {m: {"amplitude": sw.amplitudes, "error": nan_list(d.max_err),
                  "order": d.fitted_order, "predicted": None}
              for m, d in sw.models.items()}
    fig = plots.truncation_vs_amplitude(
        curves, suite_engine_errors(res, v), "max angle error vs exact (rad)",
        f"{variant_words(v)}, {fmt(sw.t_end)} s", size=(5.4, 4.1),
        reference_lines={"1 % of a": 0.01, "10 % of a": 0.1}, bar_suffix="")
    cap = ("Error of each model against the exact mechanics vs the initial amplitude a "
           "(log-log; the slope is the order), and each engine's own error in the suite's "
           "cases on this column; thin grey: 1 % and 10 % of a.")
    return (f'<figure class="answer-fig">{png_img(fig, cap, dpi=FIGURE_DPI)}<figcaption>'
            f"{esc(cap)}</figcaption></figure>")


#: the models whose order the headline table gives, in this order
TABLE_MODELS = ("paper", "consistent", "linear")


def model_rows(res: Results) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the truncation figures: one column per column variant."""
    vs = list(variants(res.truncation))
    if not vs:
        return [], []
    head = ["figure"] + [variant_words(v) for v in vs]
    rows = []
    for m in TABLE_MODELS:
        ds = [v.amplitude_sweep.models.get(m) for v in vs]
        if any(d is not None and d.fitted_order is not None for d in ds):
            rows.append([f"order of the {plots.label(m)} error in a"]
                        + [power(d.fitted_order) if d is not None else "–" for d in ds])
    budgets = [v.error_budget for v in vs]
    if len({b.amplitude for b in budgets}) == 1:
        rows.append([f"Eq. (41) error at a = {fmt(budgets[0].amplitude)} rad"]
                    + [f"{fmt(b.paper_max_err)} rad"
                       + (f" ({100 * b.paper_rel_err:.2g} %)" if b.paper_rel_err else "")
                       for b in budgets])
    thresholds = sorted({r.threshold for v in vs for r in v.validity.results})
    for thr in thresholds:
        cells = []
        for v in vs:
            r = next((r for r in v.validity.results if r.threshold == thr), None)
            cells.append("–" if r is None else (f"a = {fmt(r.amplitude)} rad" if r.amplitude
                                                 is not None else
                                                 f"not for a ≤ {fmt(v.validity.a_max)} rad"))
        rows.append([f"Eq. (41) error first reaches {100 * thr:g} % of a"] + cells)
    return head, rows


def _chain_figure(res: Results) -> str:
    """The chain study's convergence figure (a suite without the truncation study), or ''."""
    st = (res.studies or {}).get("chain")
    if st is None:
        return ""
    from crossval import plots_chain
    cap = ("Flutter coefficient P L²/EI of the N-link chain and of the beam FEM against Beck's "
           "continuous column (left); their errors and fitted laws (right).")
    return (f'<figure class="answer-fig">{png_img(plots_chain.convergence(st), cap)}'
            f"<figcaption>{esc(cap)}</figcaption></figure>")


def figures_rows(res: Results) -> list[tuple[str, str]]:
    """(figure, value) rows of the engines, the stability and the checks."""
    rows = [(f"{plots.label(e)}: worst error vs exact below flutter",
             f"{fmt(value)} rad" + (f" at {setting}" if setting else ""))
            for e, value, setting in _worst_engines(res)]
    from reference import stability as st
    p = base_params(res)
    fl, div = st.undamped_flutter_load(p), st.divergence_load(p)
    if fl:
        rows.append(("flutter load of the column", f"{fmt(fl)} N (f = {fmt(fl * p.L / p.k)})"))
    if div:
        rows.append(("divergence load", f"{fmt(div)} N"))
    cs = checks(res)
    n_pass = sum(1 for c in cs if c.get("passed"))
    rows.append(("checks of the suite", f"{n_pass} of {len(cs)} passed" if cs
                 else checks_sentence(res)[0]))
    return rows


def _cell(text: str) -> str:
    """A table cell: escaped, but an order written by ``power`` keeps its superscript."""
    m = re.fullmatch(r"a<sup>([\d.na/]+)</sup>", text)
    return f"a<sup>{esc(m.group(1))}</sup>" if m else esc(text)


def _table(head: list[str], rows: list[list[str]], tid: str, what: str) -> str:
    th = "".join(f"<th>{esc(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{_cell(c)}</td>" for c in r) + "</tr>" for r in rows)
    return table_block(f'<table class="kv" id="{tid}"><thead><tr>{th}</tr></thead>'
                       f"<tbody>{body}</tbody></table>", what)


def render(res: Results) -> str:
    items = "".join(f"<p><strong>{esc(q)}.</strong> {a}</p>" for q, a in statements(res))
    head, rows = model_rows(res)
    tables = []
    if rows:
        tables.append(_table(head, rows, "headline-models", "Eq. (41) against the exact mechanics"))
    tables.append(_table(["figure", "value"], [list(r) for r in figures_rows(res)],
                         "headline-figures", "Engines, stability and checks"))
    return (f'<div class="answer" id="answer"><div class="answer-text">{items}</div>'
            f'{_figure(res)}</div><div class="headline-tables">{"".join(tables)}</div>')


def markdown(res: Results) -> list[str]:
    lines = [f"- **{q}.** {plain(a)}" for q, a in statements(res)]
    head, rows = model_rows(res)
    if rows:
        lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(plain(c) for c in r) + " |" for r in rows]
    lines += ["", "| figure | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in figures_rows(res)]
    return lines
