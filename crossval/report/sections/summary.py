"""Summary of all cases: one row per case, each engine's and model's max error vs exact."""

from __future__ import annotations

import math

from crossval import plots
from crossval.report.data import (NOT_RUN, best_engine_error, case_check_status,
                                  summary_columns)
from crossval.report.markup import esc, figure, fmt, num_td, table_block
from crossval.results import Results, to_float

NOTE = ('<p class="note">Max angle error (rad) against the exact equations. Each engine\'s error '
        "is its error bar; the best engine error is the smallest of them in the case. A "
        'truncation error within 10x of the best engine error is marked <span class="warn">'
        "like this</span>: the engines do not resolve it clearly.</p>")


def table(res: Results) -> tuple[str, list[str]]:
    engines, models = summary_columns(res)
    head = (["case", "status", "F/F<sub>fl</sub>", "q1<sub>0</sub> (rad)", "q2<sub>0</sub> (rad)"]
            + [f"{esc(e)} vs exact" for e in engines] + ["best engine error"]
            + [f"{esc(m)} vs exact" for m in models] + ["checks"])
    md_head = (["case", "status", "F/F_fl", "q1_0", "q2_0"] + [f"{e} vs exact" for e in engines]
               + ["best engine error"] + [f"{m} vs exact" for m in models] + ["checks"])
    rows, md_rows = [], []
    for c in res.cases:
        name = c["case"]
        n_checks, failed = case_check_status(res, name)
        chk = ("—" if n_checks == 0 else
               (f"pass ({n_checks})" if not failed else f"FAIL {len(failed)}/{n_checks}"))
        chk_cls = "" if n_checks == 0 else ("pass" if not failed else "fail")
        bar = best_engine_error(res, name)
        cells = [f'<td><a href="#case-{esc(name)}">{esc(name)}</a></td>',
                 f"<td>{esc(c.get('status', ''))}</td>",
                 num_td(to_float(c.get("load_ratio"))), num_td(to_float(c.get("q1_0"))),
                 num_td(to_float(c.get("q2_0")))]
        md = [name, c.get("status", ""), fmt(to_float(c.get("load_ratio"))),
              fmt(to_float(c.get("q1_0"))), fmt(to_float(c.get("q2_0")))]
        for e in engines:
            v = res.metric(name, e, "exact", "max_err")
            cells.append(num_td(v, name, e, "exact", "max_err") if v is not None
                         else f"<td>{NOT_RUN}</td>")
            md.append(fmt(v) if v is not None else NOT_RUN)
        cells.append(f'<td class="bar" data-errorbar="{esc(name)}">{fmt(bar)}</td>')
        md.append(fmt(bar))
        for m in models:
            v = res.metric(name, m, "exact", "max_err")
            warn = "warn" if (v is not None and bar is not None and math.isfinite(v)
                              and v < 10 * bar) else ""
            cells.append(num_td(v, name, m, "exact", "max_err", cls=warn) if v is not None
                         else f"<td>{NOT_RUN}</td>")
            md.append(fmt(v) if v is not None else NOT_RUN)
        cells.append(f'<td class="{chk_cls}">{chk}</td>')
        md.append(chk)
        rows.append("<tr>" + "".join(cells) + "</tr>")
        md_rows.append(md)
    table = ('<table id="summary-table"><thead><tr>' + "".join(f"<th>{h}</th>" for h in head)
             + "</tr></thead><tbody>" + "".join(rows) + "</tbody></table>")
    md_lines = ["| " + " | ".join(md_head) + " |", "|" + "---|" * len(md_head)]
    md_lines += ["| " + " | ".join(r) + " |" for r in md_rows]
    return table, md_lines


def render(res: Results) -> str:
    sims = res.simulators()
    legend = figure(plots.legend_figure(sims), "One colour and line style per model and "
                    "engine, the same in every figure.") if sims else ""
    return NOTE + table_block(table(res)[0], "Every case: each engine's and model's max error "
                              "against exact") + legend


def markdown(res: Results) -> list[str]:
    return ["Max angle error vs exact (rad).", ""] + table(res)[1]
