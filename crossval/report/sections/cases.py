"""One section per case, each a closed block: its facts, metric table, stopped runs and its
three figures. The block's one-line summary names the case by its parameters
(``case_words``) and gives Eq. (41)'s and the best engine's error."""

from __future__ import annotations

from crossval import plots
import math

from crossval.report.data import (METRIC_ORDER, best_engine_error, case_check_status,
                                  case_params, error_series)
from crossval.report.markup import details, esc, figure, fmt, num_td, scroll
from crossval.results import Results, to_float


def _pair(a: float, b: float) -> str:
    return f"({fmt(a)}, {fmt(b)})"


def case_words(c: dict) -> str:
    """A case by its parameters: 'q0 = (0.3, 0.3) rad, F = 0.5 F_fl, with self-weight'."""
    q = [to_float(c.get(k)) for k in ("q1_0", "q2_0", "q1dot_0", "q2dot_0")]
    parts = []
    if all(math.isfinite(v) for v in q[:2]):
        parts.append(f"q0 = {_pair(q[0], q[1])} rad")
    if all(math.isfinite(v) for v in q[2:]) and (q[2] or q[3]):
        parts.append(f"q̇0 = {_pair(q[2], q[3])} rad/s")
    lr = to_float(c.get("load_ratio"))
    if math.isfinite(lr):
        parts.append("no load" if lr == 0 else f"F = {fmt(lr)} F_fl")
    g = to_float(c.get("g"))
    if math.isfinite(g):
        parts.append("with self-weight" if g > 0 else "no self-weight")
    return ", ".join(parts) or str(c.get("case", ""))


def case_summary(res: Results, c: dict) -> str:
    """The one line of a case's closed block (HTML)."""
    name = c["case"]
    bits = [f"<strong>{esc(case_words(c))}</strong>", esc(c.get("status", ""))]
    paper = res.metric(name, "paper", "exact", "max_err")
    if paper is not None:
        bits.append(f"Eq. (41) off by {fmt(paper)} rad")
    bar = best_engine_error(res, name)
    if bar is not None:
        bits.append(f"best engine {fmt(bar)} rad")
    n_checks, failed = case_check_status(res, name)
    if failed:
        bits.append(f'<span class="fail">{len(failed)} of {n_checks} checks failed</span>')
    return " · ".join(bits) + f' <small class="id">({esc(name)})</small>'


def _case_metric_table(res: Results, case: str) -> str:
    rows = res.case_metrics(case)
    if not rows:
        return '<p class="note">No metrics stored for this case.</p>'
    metrics = [m for m in METRIC_ORDER if any(r["metric"] == m for r in rows)]
    metrics += sorted({r["metric"] for r in rows} - set(metrics))
    units = {r["metric"]: r.get("unit", "") for r in rows}
    pairs = []
    for r in rows:
        if (r["a"], r["b"]) not in pairs:
            pairs.append((r["a"], r["b"]))
    val = {(r["a"], r["b"], r["metric"]): r["value"] for r in rows}
    # the keys of a shown number: (case, a, b) on its row, the metric on its column
    head = "".join(f'<th data-metric="{esc(m)}">{esc(m)}<br><small>({esc(units.get(m, ""))})'
                   "</small></th>" for m in metrics)
    body = []
    for a, b in pairs:
        cells = "".join(num_td(val[(a, b, m)]) if (a, b, m) in val else "<td></td>"
                        for m in metrics)
        body.append(f'<tr data-case="{esc(case)}" data-a="{esc(a)}" data-b="{esc(b)}">'
                    f"<td>{esc(a)} vs {esc(b)}</td>{cells}</tr>")
    return scroll(f'<table class="case-metrics"><thead><tr><th>pair (a vs b)</th>{head}</tr></thead>'
                   f"<tbody>{''.join(body)}</tbody></table>")


def _case_section(res: Results, c: dict) -> str:
    name = c["case"]
    params = case_params(c)
    ts = params.time_scale if params else None
    desc = c.get("description", "")
    facts = [f"status <strong>{esc(c.get('status', ''))}</strong>"]
    for key, lab, unit in (("F", "F", "N"), ("load_ratio", "F/F<sub>fl</sub>", ""),
                           ("f", "f", ""), ("gamma", "γ", ""), ("q1_0", "q1<sub>0</sub>", "rad"),
                           ("q2_0", "q2<sub>0</sub>", "rad"), ("q1dot_0", "q̇1<sub>0</sub>", "rad/s"),
                           ("q2dot_0", "q̇2<sub>0</sub>", "rad/s"), ("t_end", "t<sub>end</sub>", "s"),
                           ("growth_rate_measured", "growth rate (measured)", "1/s"),
                           ("growth_rate_linear", "growth rate (linear)", "1/s"),
                           ("t_fail", "t<sub>fail</sub>", "s")):
        if key in c and c[key] not in ("", None):
            facts.append(f"{lab} = {fmt(to_float(c[key]))} {unit}".rstrip())
    parts = [f'<section class="case" id="case-{esc(name)}">']
    if desc:
        parts.append(f"<p>{esc(desc)}</p>")
    parts.append(f'<p class="note">{", ".join(facts)}</p>')
    n_checks, failed = case_check_status(res, name)
    if failed:
        parts.append('<p class="fail">Failed checks: ' + esc("; ".join(
            f"{f.get('metric')} {f.get('pair')} = {fmt(f.get('value'))}, limit {f.get('limit')}"
            for f in failed)) + "</p>")
    parts.append(_case_metric_table(res, name))
    trajs = res.trajectories(name)
    bad = {n: st for n, st in res.statuses(name).items() if st[0] != "ok"}
    if bad:
        parts.append('<p class="warn">' + esc("; ".join(
            f"{n}: {status}" + (f" at t = {fmt(tf)} s" if tf is not None else "")
            + (f" ({msg})" if msg else "") for n, (status, msg, tf) in bad.items())) + "</p>")
    if not trajs:
        parts.append('<p class="note">No trajectories stored for this case.</p></section>')
        return "".join(parts)
    title = case_words(c) + (f", f = {params.f:.3g}, γ = {params.gamma:.3g}" if params else "")
    figs = [
        figure(plots.time_series({n: (t.t, t.q) for n, t in trajs.items()}, title, ts),
                f"{case_words(c)}: q1 and q2 vs time, every model and engine"),
    ]
    ref = "exact" if "exact" in trajs else next(iter(trajs))
    errs = error_series(trajs, ref)
    if errs:
        figs.append(figure(plots.error_vs_time(errs, ref, title, ts),
                            f"{case_words(c)}: angle error against {ref} vs time (log axis)"))
    figs.append(figure(plots.phase_portrait({n: (t.q, t.qdot) for n, t in trajs.items()}, title),
                        f"{case_words(c)}: phase portraits"))
    parts.append('<div class="figs">' + "".join(figs) + "</div></section>")
    return "".join(parts)


def render(res: Results) -> str:
    blocks = "".join(details(case_summary(res, c), _case_section(res, c), cls="case")
                     for c in res.cases)
    return (f'<p class="note">{len(res.cases)} cases, each one click away: its parameters, '
            "every metric, and its time series, error and phase-portrait figures.</p>" + blocks)
