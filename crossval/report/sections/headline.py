"""Headline: the findings in sentences (``crossval.report.data.findings``), then the figures
they rest on in tables (truncation orders, validity amplitudes, engine errors)."""

from __future__ import annotations

from crossval.report.data import engine_agreement, truncation_orders, validity_amplitudes
from crossval.report.markup import esc, fmt, order_text, scroll
from crossval.results import Results
from crossval.report.data import findings


def _html_table(head: list[str], rows: list[list[str]], cls: str) -> str:
    th = "".join(f"<th>{esc(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows)
    return scroll(f'<table class="{cls}"><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>')


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    return (["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            + ["| " + " | ".join(r) + " |" for r in rows])


def tables(res: Results) -> list[tuple[str, list[str], list[list[str]], str]]:
    """(caption, header, rows, css class) of the figures below the sentences."""
    out = []
    orders = truncation_orders(res.truncation)
    if orders:
        out.append(("Truncation orders: p of max error vs exact ~ a^p, fitted on the "
                    "small-amplitude range, beside the predicted order",
                    ["column", "model", "fitted p", "predicted p"],
                    [[v, m, order_text(p), order_text(q)] for v, m, p, q in orders], "orders"))
    val = validity_amplitudes(res.truncation)
    if val:
        out.append(("Validity amplitudes of the paper model: where its error first exceeds the "
                    "fraction of the amplitude", ["column", "threshold", "amplitude (rad)", "note"],
                    [[v, f"{100 * thr:g} %", fmt(a) if a is not None else "not found", reason]
                     for v, thr, a, reason in val], "validity"))
    rows = []
    for ag in engine_agreement(res):
        for st, (v, c) in sorted(ag["by_status"].items(), key=lambda kv: (kv[0] != "ok", kv[0])):
            rows.append([ag["engine"], st or "any", fmt(v), c])
    if rows:
        out.append(("Engines vs the exact equations: worst max angle error over the cases of "
                    "each status", ["engine", "case status", "max error (rad)", "worst case"],
                    rows, "engines"))
    return out


def render(res: Results) -> str:
    items = "".join(f'<li class="{cls}">{esc(s)}</li>' if cls else f"<li>{esc(s)}</li>"
                    for s, cls in findings(res))
    parts = [f'<div class="headline"><ul>{items}</ul></div>']
    for caption, head, rows, cls in tables(res):
        parts.append(f'<p class="note">{esc(caption)}.</p>' + _html_table(head, rows, cls))
    return "".join(parts)


def markdown(res: Results) -> list[str]:
    lines = [f"- {s}" for s, _ in findings(res)]
    for caption, head, rows, _ in tables(res):
        lines += ["", f"{caption}:", ""] + _md_table(head, rows)
    return lines
