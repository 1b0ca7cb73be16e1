"""``crossval report``: one self-contained HTML file (plus ``summary.md``) from stored results.

Reads a results directory in the agreed layout (``run.json``, ``cases.csv``, ``metrics.csv``,
``trajectories/<case>.npz``, ``truncation.json``, ``workprecision.json``; see the README),
calls ``crossval.plots`` for the figures and writes ``report.html`` and ``summary.md``
beside them, atomically. Nothing is simulated here: every number shown is read from the
stored results, or (linear stability, the column drawing) computed from the closed-form
functions of ``reference.stability`` / ``models.column``.

The HTML has no external reference of any kind (images are base64 PNG data URIs, the
style sheet is inline), reads offline, reflows from phone to desktop width (wide tables
scroll inside their own box) and has a print style sheet.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math
import re
from pathlib import Path

import numpy as np

from crossval import plots
from crossval.results import Results, load_results, to_float
from crossval.simulators import ordered
from models.column import ParameterError
from models.trajectory import Trajectory, atomic_write

REPORT_NAME = "report.html"
#: shown where a case did not run a simulator (n/a: ran, but the metric is undefined)
NOT_RUN = "—"
SUMMARY_NAME = "summary.md"
#: the errata of the paper's printed equations (written by the reference work)
ERRATA_PATH = Path(__file__).resolve().parent.parent / "reference" / "ERRATA.md"

#: metric columns of the per-case tables, in this order (others follow)
METRIC_ORDER = ("max_err", "rms_err", "rel_max_err", "err_growth", "freq_a", "freq_b",
                "freq_shift_rel", "amp_a", "amp_b", "amp_diff_rel", "t_compared")


# -- number formatting (the one formatter of every number in the report) ----------------
def fmt(value) -> str:
    """4 significant digits: ``%.3e`` below 1e-3 or from 1e4 on, else ``%.4g``; n/a for NaN/None."""
    if value is None:
        return "n/a"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return "n/a"
    if v == 0.0:
        return "0"
    if abs(v) < 1e-3 or abs(v) >= 1e4:
        return f"{v:.3e}"
    return f"{v:.4g}"


def _float(text) -> float:
    return to_float(text)


def _ordered(names) -> list[str]:
    return ordered(names)


# -- small analyses of the stored numbers -----------------------------------------------------
def best_engine_error(res: Results, case: str) -> float | None:
    """Smallest max_err of any engine against ``exact`` in ``case``: how finely the most
    accurate independent witness resolves the mechanics (None without engine metrics)."""
    vals = [res.metric(case, e, "exact", "max_err") for e in res.simulators() if _is_engine(e)]
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return min(vals) if vals else None


def _is_engine(name: str) -> bool:
    from models.engines import ENGINES
    return name in ENGINES


def _is_model(name: str) -> bool:
    from reference.models import MODELS
    return name in MODELS


def checks(res: Results) -> list[dict]:
    out = []
    for c in res.run.get("checks", []) or []:
        pair = c.get("pair")
        if isinstance(pair, (list, tuple)):
            pair = " vs ".join(str(p) for p in pair)
        elif pair is None and "a" in c:
            pair = f"{c.get('a')} vs {c.get('b')}"
        out.append({**c, "pair": pair or ""})
    return out


def case_check_status(res: Results, case: str) -> tuple[int, list[dict]]:
    """(number of checks on ``case``, the failed ones)."""
    cs = [c for c in checks(res) if c.get("case") == case]
    return len(cs), [c for c in cs if not c.get("passed")]


def engine_agreement(res: Results) -> list[dict]:
    """Per engine: max of max_err vs exact over the cases of each status, and where."""
    status = {c["case"]: c.get("status", "") for c in res.cases}
    out = []
    for e in [s for s in res.simulators() if _is_engine(s)]:
        rows = [r for r in res.metrics if r["a"] == e and r["b"] == "exact"
                and r["metric"] == "max_err" and math.isfinite(r["value"])]
        by = {}
        for r in rows:
            st = status.get(r["case"], "")
            if st not in by or r["value"] > by[st][0]:
                by[st] = (r["value"], r["case"])
        out.append({"engine": e, "n_cases": len(rows), "by_status": by})
    return out


def _variants(trunc) -> tuple:
    """The column variants of a ``TruncationStudy`` (self-weight on/off x load fraction)."""
    return trunc.variants if trunc is not None else ()


def _variant_label(v) -> str:
    g = "self-weight on" if v.gravity else "no self-weight"
    return f"{v.name} ({g}, F = {fmt(v.load_fraction)} x flutter load)"


def truncation_orders(trunc) -> list[tuple[str, str, float | None, float | None]]:
    """(variant, model, fitted order, predicted order) from the amplitude sweeps."""
    return [(v.name, m, d.fitted_order, d.predicted_order)
            for v in _variants(trunc) for m, d in v.amplitude_sweep.models.items()]


def validity_amplitudes(trunc) -> list[tuple[str, float, float | None, str]]:
    """(variant, threshold, amplitude or None, reason) of the paper model's validity limits."""
    return [(v.name, r.threshold, r.amplitude, r.reason or "")
            for v in _variants(trunc) for r in v.validity.results]


# -- Markdown (ERRATA.md) to HTML: headings, paragraphs, lists, tables, code ----------------
#: emphasis only where it opens after a non-word character and closes before one, so that
#: formulas such as L*g*m*q1**4/8 outside code spans stay as they are
_INLINE = [
    (re.compile(r"(?<![\w*])\*\*(?=\S)(.+?)(?<=\S)\*\*(?![\w*])"), r"<strong>\1</strong>"),
    (re.compile(r"(?<![\w*])\*(?=[^\s*])(.+?)(?<=[^\s*])\*(?![\w*])"), r"<em>\1</em>"),
    (re.compile(r"(?<![\w])_(?=\S)(.+?)(?<=\S)_(?!\w)"), r"<em>\1</em>"),
]


def inline_html(text: str) -> str:
    """Escape, then code spans, bold, italics; links keep their text only (no href)."""
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for p in parts:
        if len(p) >= 2 and p.startswith("`") and p.endswith("`"):
            out.append(f"<code>{html.escape(p[1:-1])}</code>")
            continue
        p = re.sub(r"\[([^\]]+)\]\(([^)]*)\)", r"\1", p)
        p = html.escape(p, quote=False)
        for rx, rep in _INLINE:
            p = rx.sub(rep, p)
        out.append(p)
    return "".join(out)


def _table_row(line: str) -> list[str]:
    s = line.strip()
    if s.startswith("|"):
        s = s[1:]
    if s.endswith("|"):
        s = s[:-1]
    return [c.strip() for c in re.split(r"(?<!\\)\|", s)]


def markdown_to_html(md: str, heading_offset: int = 2) -> str:
    """A small Markdown subset (what ERRATA.md uses) to HTML; tables get scroll wrappers."""
    md = re.sub(r"<!--.*?-->", "", md, flags=re.S)  # HTML comments (markers for tools)
    lines = md.splitlines()
    out: list[str] = []
    para: list[str] = []
    i = 0

    def flush():
        if para:
            out.append(f"<p>{inline_html(' '.join(para))}</p>")
            para.clear()

    while i < len(lines):
        line = lines[i]
        s = line.strip()
        if s.startswith("```"):
            flush()
            j = i + 1
            code = []
            while j < len(lines) and not lines[j].strip().startswith("```"):
                code.append(lines[j])
                j += 1
            out.append(f"<pre>{html.escape(chr(10).join(code))}</pre>")
            i = j + 1
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", s)
        if m:
            flush()
            level = min(len(m.group(1)) + heading_offset, 6)
            out.append(f"<h{level}>{inline_html(m.group(2))}</h{level}>")
            i += 1
            continue
        if s.startswith("|") and i + 1 < len(lines) and re.match(r"^\|?\s*:?-{2,}", lines[i + 1].strip()):
            flush()
            head = _table_row(s)
            rows = []
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                rows.append(_table_row(lines[j]))
                j += 1
            th = "".join(f"<th>{inline_html(c)}</th>" for c in head)
            body = "".join("<tr>" + "".join(f"<td>{inline_html(c)}</td>" for c in r) + "</tr>"
                           for r in rows)
            out.append(f'<div class="scroll" style="overflow-x:auto"><table class="md">'
                       f"<thead><tr>{th}</tr></thead><tbody>{body}</tbody></table></div>")
            i = j
            continue
        m = re.match(r"^(\s*)([-*+]|\d+[.)])\s+(.*)$", line)
        if m:
            flush()
            ordered = m.group(2)[0].isdigit()
            tag = "ol" if ordered else "ul"
            items = []
            j = i
            while j < len(lines):
                mm = re.match(r"^(\s*)([-*+]|\d+[.)])\s+(.*)$", lines[j])
                if mm:
                    items.append(mm.group(3))
                elif lines[j].strip() and lines[j].startswith((" ", "\t")) and items:
                    items[-1] += " " + lines[j].strip()
                else:
                    break
                j += 1
            out.append(f"<{tag}>" + "".join(f"<li>{inline_html(it)}</li>" for it in items) + f"</{tag}>")
            i = j
            continue
        if not s:
            flush()
        elif s.startswith(">"):
            flush()
            out.append(f"<blockquote>{inline_html(s.lstrip('> '))}</blockquote>")
        else:
            para.append(s)
        i += 1
    flush()
    return "\n".join(out)


# -- HTML helpers ------------------------------------------------------------------------------
def _png_img(fig, alt: str) -> str:
    from crossval.plots import figure_to_png
    data = base64.b64encode(figure_to_png(fig)).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def _figure(fig, caption: str) -> str:
    return f"<figure>{_png_img(fig, caption)}<figcaption>{html.escape(caption)}</figcaption></figure>"


def _scroll(table_html: str) -> str:
    return f'<div class="scroll" style="overflow-x:auto">{table_html}</div>'


def _esc(x) -> str:
    return html.escape(str(x))


def _num_td(value, case=None, a=None, b=None, metric=None, cls="") -> str:
    attrs = ""
    if metric is not None:
        attrs = (f' data-case="{_esc(case)}" data-a="{_esc(a)}" data-b="{_esc(b)}"'
                 f' data-metric="{_esc(metric)}"')
    c = f' class="{cls}"' if cls else ""
    return f"<td{attrs}{c}>{fmt(value)}</td>"


CSS = """
*{box-sizing:border-box}
html{-webkit-text-size-adjust:100%;text-size-adjust:100%}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif;
 color:#111;background:#fff;margin:0 auto;max-width:1200px;padding:0 12px 48px;line-height:1.45;
 overflow-wrap:anywhere}
h1{font-size:1.6rem;margin:.8em 0 .3em}h2{font-size:1.3rem;margin-top:1.6em;border-bottom:1px solid #ccc}
h3{font-size:1.1rem;margin-top:1.3em}h4,h5,h6{font-size:1rem}
img{max-width:100%;height:auto;display:block}
figure{margin:0 0 10px}figcaption{font-size:.8rem;color:#555}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(100%,460px),1fr));gap:10px 16px;
 align-items:start}
.scroll{overflow-x:auto;-webkit-overflow-scrolling:touch;max-width:100%;margin:6px 0 12px}
table{border-collapse:collapse;font-size:.82rem;font-variant-numeric:tabular-nums}
th,td{border:1px solid #ccc;padding:3px 6px;text-align:right;white-space:nowrap;vertical-align:top}
th{background:#f3f3f3}th:first-child,td:first-child{text-align:left}
table.md td,table.md th{white-space:normal;text-align:left;min-width:7em}
table.kv td{text-align:left;white-space:normal}table.kv td:first-child{white-space:nowrap}
.pass{color:#176b2c}.fail{color:#b42318;font-weight:600}.warn{color:#8a5a00}
#summary-table th{white-space:normal;min-width:4.5em}
.headline{border:1px solid #bbb;border-radius:6px;padding:6px 14px;background:#fafafa}
.headline li{margin:.25em 0}
nav ul{columns:2 14em;padding-left:1.2em;font-size:.9rem}
code,pre{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;font-size:.85em}
pre{white-space:pre-wrap;background:#f6f6f6;padding:6px}
.note{color:#555;font-size:.9rem}
@media print{
 nav{display:none}
 body{max-width:none;padding:0;font-size:10pt}
 .scroll{overflow:visible!important}
 table{font-size:7pt;max-width:100%}
 th,td,#summary-table th{white-space:normal!important;padding:1px 3px;min-width:0}
 figure,table,.headline{break-inside:avoid}
 h1,h2,h3,h4{break-after:avoid}
 section.case{break-before:page}
 a{color:inherit;text-decoration:none}
 .figs{grid-template-columns:1fr 1fr}
}
"""


# -- sections ---------------------------------------------------------------------------------------
def _headline(res: Results) -> tuple[str, list[str]]:
    """(HTML, Markdown lines) of the headline."""
    items_html, items_md = [], []
    trunc = res.truncation
    orders = truncation_orders(trunc)
    if orders:
        by_var: dict[str, list[str]] = {}
        for var, m, p, q in orders:
            by_var.setdefault(var, []).append(
                f"{m} {_order(p)}" + (f" (predicted {_order(q)})" if q is not None else ""))
        txt = "; ".join(f"{var}: " + ", ".join(v) for var, v in by_var.items())
        items_html.append("<li><strong>Truncation orders</strong> found (max error against the "
                          "exact equations ~ amplitude<sup>p</sup>): " + _esc(txt) + "</li>")
        items_md.append(f"- **Truncation orders** (error ~ amplitude^p): {txt}")
    else:
        items_html.append('<li class="warn"><strong>Truncation orders</strong>: truncation.json is '
                          "missing from the results; no amplitude sweep to show.</li>")
        items_md.append("- **Truncation orders**: truncation.json missing")
    val = validity_amplitudes(trunc)
    if val:
        txt = "; ".join(f"{var}: {100 * thr:g} % " + (f"at a = {fmt(a)} rad" if a is not None
                                                       else f"not found ({reason})")
                        for var, thr, a, reason in val)
        items_html.append("<li><strong>Validity amplitudes</strong> of the paper model (its "
                          "error first exceeds the given fraction of the amplitude): "
                          + _esc(txt) + "</li>")
        items_md.append(f"- **Validity amplitudes** of the paper model: {txt}")
    for ag in engine_agreement(res):
        parts = [f"{fmt(v)} rad ({st or 'any'} cases, worst {c})"
                 for st, (v, c) in sorted(ag["by_status"].items(),
                                          key=lambda kv: (kv[0] != "ok", kv[0]))]
        txt = "; ".join(parts) if parts else "no metrics"
        items_html.append(f"<li><strong>{_esc(ag['engine'])}</strong> vs exact equations, max "
                          f"angle error over {ag['n_cases']} cases: {_esc(txt)}</li>")
        items_md.append(f"- **{ag['engine']}** vs exact, max angle error: {txt}")
    cs = checks(res)
    failed = [c for c in cs if not c.get("passed")]
    if not cs:
        items_html.append('<li class="warn">No checks are declared in the suite.</li>')
        items_md.append("- No checks declared")
    elif not failed:
        items_html.append(f'<li class="pass"><strong>All {len(cs)} checks passed.</strong></li>')
        items_md.append(f"- All {len(cs)} checks passed")
    else:
        lst = ", ".join(f"{c.get('case')}: {c.get('metric')} {c.get('pair')} = {fmt(c.get('value'))} "
                        f"(limit {c.get('limit')})" for c in failed)
        items_html.append(f'<li class="fail"><strong>{len(failed)} of {len(cs)} checks failed</strong>: '
                          f"{_esc(lst)}</li>")
        items_md.append(f"- **{len(failed)} of {len(cs)} checks FAILED**: {lst}")
    return '<div class="headline"><ul>' + "".join(items_html) + "</ul></div>", items_md


def _order(p) -> str:
    """An order of convergence: 2 decimals (n/a when undefined)."""
    return "n/a" if p is None or not math.isfinite(float(p)) else f"{float(p):.2f}"


def _summary_columns(res: Results) -> tuple[list[str], list[str]]:
    sims = res.simulators()
    engines = [s for s in sims if _is_engine(s) and
               any(r["a"] == s and r["b"] == "exact" for r in res.metrics)]
    models = [s for s in sims if _is_model(s) and s != "exact" and
              any(r["a"] == s and r["b"] == "exact" for r in res.metrics)]
    return engines, models


def _summary_table(res: Results) -> tuple[str, list[str]]:
    engines, models = _summary_columns(res)
    head = (["case", "status", "F/F<sub>fl</sub>", "q1<sub>0</sub> (rad)", "q2<sub>0</sub> (rad)"]
            + [f"{_esc(e)} vs exact" for e in engines] + ["best engine error"]
            + [f"{_esc(m)} vs exact" for m in models] + ["checks"])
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
        cells = [f'<td><a href="#case-{_esc(name)}">{_esc(name)}</a></td>',
                 f"<td>{_esc(c.get('status', ''))}</td>",
                 _num_td(_float(c.get("load_ratio"))), _num_td(_float(c.get("q1_0"))),
                 _num_td(_float(c.get("q2_0")))]
        md = [name, c.get("status", ""), fmt(_float(c.get("load_ratio"))),
              fmt(_float(c.get("q1_0"))), fmt(_float(c.get("q2_0")))]
        for e in engines:
            v = res.metric(name, e, "exact", "max_err")
            cells.append(_num_td(v, name, e, "exact", "max_err") if v is not None
                         else f"<td>{NOT_RUN}</td>")
            md.append(fmt(v) if v is not None else NOT_RUN)
        cells.append(f'<td class="bar" data-errorbar="{_esc(name)}">{fmt(bar)}</td>')
        md.append(fmt(bar))
        for m in models:
            v = res.metric(name, m, "exact", "max_err")
            warn = "warn" if (v is not None and bar is not None and math.isfinite(v)
                              and v < 10 * bar) else ""
            cells.append(_num_td(v, name, m, "exact", "max_err", cls=warn) if v is not None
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
    return _scroll(table), md_lines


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
    head = "".join(f"<th>{_esc(m)}<br><small>({_esc(units.get(m, ''))})</small></th>" for m in metrics)
    body = []
    for a, b in pairs:
        cells = "".join(_num_td(val[(a, b, m)], case, a, b, m) if (a, b, m) in val else "<td></td>"
                        for m in metrics)
        body.append(f"<tr><td>{_esc(a)} vs {_esc(b)}</td>{cells}</tr>")
    return _scroll(f'<table class="case-metrics"><thead><tr><th>pair (a vs b)</th>{head}</tr></thead>'
                   f"<tbody>{''.join(body)}</tbody></table>")


def _error_series(trajs: dict[str, Trajectory], ref: str) -> dict[str, tuple]:
    """name -> (t, max(|q1 - q1_ref|, |q2 - q2_ref|)) on the reference's samples (Hermite
    resampling of ``crossval.metrics.resample``, exact at shared samples)."""
    from crossval.metrics import resample
    out = {}
    r = trajs[ref]
    for name, tr in trajs.items():
        if name == ref or len(tr.t) < 2:
            continue
        ra = resample(tr, r.t)
        rb = resample(r, ra.t)
        out[name] = (ra.t, np.max(np.abs(ra.q - rb.q), axis=1))
    return out


def _case_params(row: dict):
    from models.column import ColumnParams
    try:
        return ColumnParams(**{k: _float(row[k]) for k in ("m", "L", "k", "g", "F")})
    except (KeyError, ParameterError):
        return None


def _case_section(res: Results, c: dict) -> str:
    name = c["case"]
    params = _case_params(c)
    ts = params.time_scale if params else None
    desc = c.get("description", "")
    facts = [f"status <strong>{_esc(c.get('status', ''))}</strong>"]
    for key, lab, unit in (("F", "F", "N"), ("load_ratio", "F/F<sub>fl</sub>", ""),
                           ("f", "f", ""), ("gamma", "γ", ""), ("q1_0", "q1<sub>0</sub>", "rad"),
                           ("q2_0", "q2<sub>0</sub>", "rad"), ("q1dot_0", "q̇1<sub>0</sub>", "rad/s"),
                           ("q2dot_0", "q̇2<sub>0</sub>", "rad/s"), ("t_end", "t<sub>end</sub>", "s"),
                           ("growth_rate_measured", "growth rate (measured)", "1/s"),
                           ("growth_rate_linear", "growth rate (linear)", "1/s"),
                           ("t_fail", "t<sub>fail</sub>", "s")):
        if key in c and c[key] not in ("", None):
            facts.append(f"{lab} = {fmt(_float(c[key]))} {unit}".rstrip())
    parts = [f'<section class="case" id="case-{_esc(name)}"><h3>{_esc(name)}</h3>']
    if desc:
        parts.append(f"<p>{_esc(desc)}</p>")
    parts.append(f'<p class="note">{", ".join(facts)}</p>')
    n_checks, failed = case_check_status(res, name)
    if failed:
        parts.append('<p class="fail">Failed checks: ' + _esc("; ".join(
            f"{f.get('metric')} {f.get('pair')} = {fmt(f.get('value'))}, limit {f.get('limit')}"
            for f in failed)) + "</p>")
    parts.append(_case_metric_table(res, name))
    trajs = res.trajectories(name)
    bad = {n: st for n, st in res.statuses(name).items() if st[0] != "ok"}
    if bad:
        parts.append('<p class="warn">' + _esc("; ".join(
            f"{n}: {status}" + (f" at t = {fmt(tf)} s" if tf is not None else "")
            + (f" ({msg})" if msg else "") for n, (status, msg, tf) in bad.items())) + "</p>")
    if not trajs:
        parts.append('<p class="note">No trajectories stored for this case.</p></section>')
        return "".join(parts)
    title = f"{name}: " + (f"f = {params.f:.3g}, γ = {params.gamma:.3g}" if params else "")
    figs = [
        _figure(plots.time_series({n: (t.t, t.q) for n, t in trajs.items()}, title, ts),
                f"{name}: q1 and q2 vs time, every model and engine"),
    ]
    ref = "exact" if "exact" in trajs else next(iter(trajs))
    errs = _error_series(trajs, ref)
    if errs:
        figs.append(_figure(plots.error_vs_time(errs, ref, title, ts),
                            f"{name}: angle error against {ref} vs time (log axis)"))
    figs.append(_figure(plots.phase_portrait({n: (t.q, t.qdot) for n, t in trajs.items()}, title),
                        f"{name}: phase portraits"))
    parts.append('<div class="figs">' + "".join(figs) + "</div></section>")
    return "".join(parts)


def _column_section(res: Results) -> str:
    """The model drawn undeformed and in deformed snapshots over one period of the lower
    linear mode of the largest-amplitude loaded case (F > 0) that finished."""
    from models.column import DEFAULT_COLUMN, follower_direction, node_positions
    from reference.stability import natural_frequencies

    def amplitude(c):
        return max(abs(_float(c.get("q1_0"))), abs(_float(c.get("q2_0"))))

    finished = [c for c in res.cases if c.get("status") == "ok" and math.isfinite(amplitude(c))]
    loaded = [c for c in finished if _float(c.get("F")) > 0]
    best = max(loaded or finished, key=amplitude, default=None)
    L = DEFAULT_COLUMN.L
    snaps, scale, last_q2 = [], 1.0, 0.35
    cap = "the column in an illustrative deformed configuration (no trajectory stored)"
    if best is not None:
        params = _case_params(best)
        L = params.L if params else L
        trajs = res.trajectories(best["case"])
        tr = trajs.get("exact") or next(iter(trajs.values()), None)
        if tr is not None and params is not None:
            qmax = float(np.max(np.abs(tr.q)))
            scale = 1.0 if qmax >= 0.25 or qmax == 0 else float(np.ceil(0.3 / qmax))
            period = 2 * math.pi / natural_frequencies(params)[0]
            times = [k * period / 6 for k in range(6) if k * period / 6 <= tr.t[-1]]
            idx = sorted({int(np.argmin(np.abs(tr.t - t))) for t in times})
            for i in idx:
                A, B, C = node_positions(scale * tr.q[i, 0], scale * tr.q[i, 1], L)
                snaps.append((float(tr.t[i]), A, B, C))
            last_q2 = scale * tr.q[idx[-1], 1]
            cap = (f"the column undeformed (dashed) and at six instants over one period "
                   f"({fmt(period)} s) of the lower linear mode in case {best['case']} "
                   f"(exact equations, F = {fmt(_float(best.get('F')))} N)")
    if not snaps:
        A, B, C = node_positions(0.2, last_q2, L)
        snaps = [(0.0, A, B, C)]
    fig = plots.column_drawing(L, snaps, follower_direction(last_q2), scale,
                               "two-bar Beck's column")
    return _figure(fig, cap[0].upper() + cap[1:] + ". Masses 2m at B and m at C; torsional "
                   "springs k at A and B; the follower force F acts at C along C→B.")


def _base_params(res: Results):
    """The suite's column with F = 0 (first case with self-weight, else the first case)."""
    from models.column import DEFAULT_COLUMN
    rows = sorted(res.cases, key=lambda c: -(_float(c.get("g")) > 0))
    for c in rows:
        p = _case_params(c)
        if p is not None:
            return p.with_(F=0.0)
    return DEFAULT_COLUMN


def _stability_section(res: Results) -> str:
    from reference import stability as st
    p = _base_params(res)
    fl = st.flutter_load(p)
    bounds = st.flutter_boundaries(p)
    F_max = 1.3 * (max(bounds) if bounds else (fl or 5 * p.k / p.L))
    loads = np.linspace(0.0, F_max, 500)
    paths = st.frequency_paths(p, loads)
    figs = [_figure(plots.frequency_paths(paths["F"], paths["frequency"], paths["growth_rate"], fl,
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
    figs.append(_figure(plots.stability_map(f_vals, g_vals, codes,
                                            {"flutter boundary, closed form (S2)":
                                             (np.array(f_line), g_line)},
                                            marker, "stability of the straight column"),
                        "Regions of the (f, γ) plane from the eigenvalues of the linearization, "
                        "with the closed-form flutter boundary (S2) drawn over them."))
    rep = st.stability_report(p.with_(F=0.0))
    facts = (f"Flutter load {fmt(fl)} N (f = {fmt(fl * p.L / p.k if fl else None)}), closed form "
             f"{fmt(rep['flutter_load_closed_form'])} N; divergence load "
             f"{fmt(rep['divergence_load'])} N; Ziegler's load of the weightless column "
             f"{fmt(rep['ziegler_flutter_load_g0'])} N; linear frequencies at F = 0: "
             + ", ".join(fmt(w) for w in rep["frequencies"]) + " rad/s.")
    return f'<p>{_esc(facts)}</p><div class="figs">{"".join(figs)}</div>'


def _truncation_section(res: Results) -> str:
    trunc = res.truncation
    if not trunc:
        return ('<p class="warn">truncation.json is missing from this results directory: the '
                "truncation study (amplitude sweep, backbone curves, error budget) was not run.</p>")
    return _render_truncation(trunc, res)


def _suite_engine_errors(res: Results, variant) -> dict[str, tuple]:
    """Engine vs exact max_err of the suite's cases on the variant's column (same g and load
    ratio, from rest), by initial amplitude max |q0|: the engines' error bars."""
    g_on = variant.gravity
    frac = variant.load_fraction
    amp_case = {}
    for c in res.cases:
        lr = _float(c.get("load_ratio"))
        if ((_float(c.get("g")) > 0) != g_on or not math.isfinite(lr) or abs(lr - frac) > 1e-6
                or _float(c.get("q1dot_0")) != 0 or _float(c.get("q2dot_0")) != 0):
            continue
        amp_case[c["case"]] = max(abs(_float(c.get("q1_0"))), abs(_float(c.get("q2_0"))))
    out = {}
    for e in [s for s in res.simulators() if _is_engine(s)]:
        pts = sorted((amp_case[r["case"]], r["value"]) for r in res.metrics
                     if r["case"] in amp_case and r["a"] == e and r["b"] == "exact"
                     and r["metric"] == "max_err" and math.isfinite(r["value"]))
        if pts:
            out[e] = ([p[0] for p in pts], [p[1] for p in pts])
    return out


def _nan(values) -> list[float]:
    return [math.nan if x is None else x for x in values]


def _sweep_figure(v, res: Results, vlabel: str, title: str, notes: list[str]) -> list[str]:
    sweep = v.amplitude_sweep
    if not sweep.amplitudes or not sweep.models:
        return []
    curves = {m: {"amplitude": sweep.amplitudes, "error": _nan(d.max_err),
                  "order": d.fitted_order, "predicted": d.predicted_order}
              for m, d in sweep.models.items()}
    fig = _figure(plots.truncation_vs_amplitude(
        curves, _suite_engine_errors(res, v), "max angle error vs exact (rad)", title),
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
    curves = {n: (_nan(d.amplitude_measured), _nan(d.frequency)) for n, d in bb.simulators.items()}
    fig = _figure(plots.backbone_curves(curves, bb.linear_frequencies[:1], title),
                  f"{vlabel}: backbone curves, frequency of q1 vs its measured "
                  "amplitude, every model and engine, started on the lower linear mode.")
    errs = [f"{n} at a = {fmt(a)}: {m}" for n, d in bb.simulators.items()
            for a, st, m in zip(d.amplitudes, d.status, d.message) if st == "error"]
    if errs:
        notes.append("Backbone runs that raised: " + "; ".join(errs) + ".")
    return [fig]


#: columns of the error-budget table: (heading, BudgetTerm field)
_BUDGET_COLUMNS = (("share", "share"), ("max error with it restored (rad)", "max_err_restored"),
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
        figs.append(_figure(plots.error_budget(
            names, shares, None, "share of the paper model's error (-)",
            f"{title}, a = {fmt(budget.amplitude)} rad"),
            f"{vlabel}: error budget. Share of the paper model's error "
            f"(max {fmt(budget.paper_max_err)} rad) carried by each truncated "
            "term, found by restoring that exact term in turn. " + budget.share_definition))
    cols = [(lab, f) for lab, f in _BUDGET_COLUMNS
            if any(getattr(d, f) is not None for d in terms.values())]
    rows = "".join(
        f"<tr><td>{_esc(t)}</td><td style=\"text-align:left;white-space:normal\">"
        f"{_esc(d.description)}</td>" + "".join(_num_td(getattr(d, f)) for _, f in cols)
        + "</tr>" for t, d in terms.items())
    head = "".join(f"<th>{_esc(lab)}</th>" for lab, _ in cols)
    table = _scroll('<table class="budget"><thead><tr><th>term</th>'
                    f"<th>what is restored</th>{head}</tr></thead><tbody>{rows}"
                    "</tbody></table>")
    notes.append(f"Error budget at a = {fmt(budget.amplitude)} rad: paper error "
                 f"{fmt(budget.paper_max_err)} rad; with all four terms restored "
                 f"{fmt(budget.all_restored_max_err)} rad.")
    return figs, table


def _render_truncation(trunc, res: Results) -> str:
    """Per column variant: amplitude sweep, backbone curves, error budget, validity."""
    parts = []
    variants = _variants(trunc)
    if not variants:
        return ('<p class="warn">truncation.json holds no column variants this report can '
                "draw.</p>")
    for v in variants:
        vlabel = _variant_label(v)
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
        parts.append(f"<h3>{_esc(vlabel)}</h3>")
        parts.append("".join(f'<p class="note">{_esc(n)}</p>' for n in notes))
        parts.append('<div class="figs">' + "".join(figs) + "</div>" + table)
    return "".join(parts)


def _workprecision_rows(series) -> str:
    rows = []
    for s in series:
        if not s.available:
            rows.append(f"<tr><td>{_esc(s.name)}</td><td colspan=\"7\" class=\"warn\" "
                        f"style=\"text-align:left;white-space:normal\">unavailable: "
                        f"{_esc(s.reason)}</td></tr>")
            continue
        for p in s.points:
            rows.append(
                f"<tr><td>{_esc(s.name)}</td><td>{_esc(s.setting_name)} = "
                f"{fmt(p.setting)}</td>{_num_td(p.mean_step)}{_num_td(p.max_err)}"
                f"{_num_td(p.wall_time)}<td>{_esc(p.status)}</td>"
                f"<td>{_order(s.fitted_order)}</td><td>{_order(s.declared_order)}</td>"
                "</tr>")
    return "".join(rows)


def _workprecision_section(res: Results) -> str:
    wp = res.workprecision
    if not wp:
        return ('<p class="warn">workprecision.json is missing from this results directory: '
                "no engine convergence or work-precision data to show (a "
                "<code>[workprecision]</code> section in the suite makes <code>crossval run</code> "
                "write it).</p>")
    ref, case = wp.reference, wp.case
    title = f"{case.description}; f = {fmt(case.f)}, γ = {fmt(case.gamma)}"
    figs = [_figure(plots.convergence(wp.series, ref.error_floor, title),
                    "Convergence: max angle error against the exact equations vs step size (left) "
                    "and vs tolerance (right); observed and declared orders in the legend."),
            _figure(plots.work_precision(wp.series, ref.error_floor, title),
                    "Work-precision: max angle error vs wall-clock time for each engine and "
                    "integrator at several settings (lower left is better).")]
    table = _scroll('<table class="wp"><thead><tr><th>engine / integrator</th><th>setting</th>'
                    "<th>mean step (s)</th><th>max error (rad)</th><th>wall time (s)</th>"
                    "<th>status</th><th>fitted order</th><th>declared order</th></tr></thead>"
                    f"<tbody>{_workprecision_rows(wp.series)}</tbody></table>")
    note = (f"Reference: exact equations, {ref.method} at rtol "
            f"{fmt(ref.rtol)}; its error floor (distance to the same run at 10x the "
            f"tolerance) {fmt(ref.error_floor)} rad. Error = {wp.error_definition}. "
            f"Orders fitted over finished runs above {fmt(ref.floor_factor)} x that floor, "
            f"against dt (fixed-step), the mean step (DOP853, Radau) or rtol (adaptive engines). "
            f"Wall times are single runs (best of {wp.config['repeats']}) "
            "on the machine that ran the suite, possibly beside other tasks: compare them "
            f"within one report. Study wall time {fmt(wp.wall_time)} s.")
    return f'<p class="note">{_esc(note)}</p><div class="figs">{"".join(figs)}</div>{table}'


def _errata_section() -> str:
    if not ERRATA_PATH.is_file():
        return ('<p class="warn">reference/ERRATA.md is missing: the errata of the paper\'s '
                "printed equations have not been written yet.</p>")
    return markdown_to_html(ERRATA_PATH.read_text(encoding="utf-8"), heading_offset=2)


def _flatten(d, prefix="") -> list[tuple[str, object]]:
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        out.append((prefix, f"{len(d)} entries"))
    else:
        out.append((prefix, d))
    return out


def _provenance_section(res: Results) -> str:
    run = res.run
    skip = {"checks", "cases"}
    kv = []
    for k, v in _flatten({k: v for k, v in run.items() if k not in skip}):
        if isinstance(v, float):
            v = fmt(v)
        elif isinstance(v, list):
            v = ", ".join(str(x) for x in v)
        kv.append(f"<tr><td>{_esc(k)}</td><td>{_esc(v)}</td></tr>")
    kv.append(f"<tr><td>report generated</td><td>"
              f"{_esc(_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds'))}</td></tr>")
    out = [_scroll(f'<table class="kv"><tbody>{"".join(kv)}</tbody></table>')]
    wall = _wall_times(run)
    if wall:
        sims = _ordered({s for per in wall.values() for s in per})
        head = "".join(f"<th>{_esc(s)}</th>" for s in sims)
        body = "".join(f"<tr><td>{_esc(c)}</td>" + "".join(_num_td(per.get(s)) for s in sims)
                       + "</tr>" for c, per in wall.items())
        out.append("<h3>Wall time per case and simulator (s)</h3>")
        out.append(_scroll(f"<table><thead><tr><th>case</th>{head}</tr></thead>"
                           f"<tbody>{body}</tbody></table>"))
    return "".join(out)


def _wall_times(run: dict) -> dict[str, dict[str, float]]:
    """{case: {simulator: seconds, "case total": seconds}} from run.json's per-case records."""
    cases = run.get("cases")
    if isinstance(cases, dict):
        cases = [{"case": k, **v} for k, v in cases.items() if isinstance(v, dict)]
    out = {}
    for c in cases if isinstance(cases, list) else []:
        if not isinstance(c, dict):
            continue
        per = {}
        sims = c.get("simulators")
        if isinstance(sims, dict):
            per = {s: _float(d.get("wall_time")) for s, d in sims.items() if isinstance(d, dict)}
        if c.get("wall_time") is not None:
            per["case total"] = _float(c["wall_time"])
        if per:
            out[str(c.get("case", c.get("name", "?")))] = per
    return out


def _checks_table(res: Results) -> str:
    cs = checks(res)
    if not cs:
        return '<p class="note">The suite declares no checks.</p>'
    rows = "".join(
        f"<tr><td>{_esc(c.get('case'))}</td><td>{_esc(c.get('metric'))}</td>"
        f"<td>{_esc(c.get('pair'))}</td>{_num_td(c.get('value'))}<td>{_esc(c.get('limit'))}</td>"
        f'<td class="{"pass" if c.get("passed") else "fail"}">'
        f'{"pass" if c.get("passed") else "FAIL"}</td>'
        f'<td style="text-align:left">{_esc(c.get("reason", ""))}</td></tr>' for c in cs)
    return _scroll('<table class="checks"><thead><tr><th>case</th><th>metric</th><th>pair</th>'
                   "<th>value</th><th>limit</th><th>result</th><th>reason</th></tr></thead>"
                   f"<tbody>{rows}</tbody></table>")


# -- the whole page ---------------------------------------------------------------------------
def render(res: Results) -> tuple[str, str]:
    """(HTML page, Markdown summary) of the results."""
    from crossval import report_chain, report_damped
    suite = res.run.get("suite") or res.run.get("suite_name") or res.root.name
    if isinstance(suite, dict):
        suite = suite.get("name", res.root.name)
    headline_html, headline_md = _headline(res)
    summary_html, summary_md = _summary_table(res)
    sims = res.simulators()
    toc = [("headline", "Headline"), ("summary", "Summary of all cases"), ("model", "The model"),
           ("truncation", "Truncation study"), ("engines", "Engine accuracy and cost"),
           ("stability", "Linear stability"), ("cases", "Cases"), ("checks", "Checks"),
           ("errata", "Errata"),
           ("provenance", "Provenance")]
    nav = ('<nav><ul>' + "".join(f'<li><a href="#{i}">{_esc(t)}</a></li>' for i, t in toc)
           + "</ul></nav>")
    missing = ""
    if res.missing:
        missing = (f'<p class="warn">Missing from the results: {_esc(", ".join(res.missing))}.</p>')
    legend = _figure(plots.legend_figure(sims), "One colour and line style per model and "
                     "engine, the same in every figure.") if sims else ""
    body = [
        f"<h1>Beck's column under a follower force: cross-validation report — {_esc(suite)}</h1>",
        f'<p class="note">{len(res.cases)} cases; simulators: {_esc(", ".join(sims))}. '
        "Angles are the paper's absolute angles q1, q2 of the bars from the vertical (rad); "
        "f = FL/k, γ = mgL/k, τ = t·sqrt(k/(mL²)). Errors are maximum angle differences "
        "(rad) over the run unless stated.</p>",
        nav, missing,
        '<section id="headline"><h2>Headline</h2>', headline_html, "</section>",
        '<section id="summary"><h2>Summary of all cases</h2>',
        '<p class="note">Max angle error (rad) against the exact equations. Each engine\'s error '
        "is its error bar; the best engine error is the smallest of them in the case. A "
        'truncation error within 10x of the best engine error is marked <span class="warn">'
        "like this</span>: the engines do not resolve it clearly.</p>", summary_html, legend,
        "</section>",
        '<section id="model"><h2>The model</h2>', _column_section(res), "</section>",
        '<section id="truncation"><h2>Truncation study</h2>', _truncation_section(res), "</section>",
        '<section id="engines"><h2>Engine accuracy and cost</h2>', _workprecision_section(res),
        "</section>",
        '<section id="stability"><h2>Linear stability</h2>', _stability_section(res), "</section>",
        report_damped.section(res),  # joint damping (issue 11); empty without damped cases
        report_chain.section(res),  # N-link chains (issue 12); empty without chain cases
        '<section id="cases"><h2>Cases</h2>',
        "".join(_case_section(res, c) for c in res.cases), "</section>",
        f'<section id="checks"><h2>Checks ({len(checks(res))})</h2>', _checks_table(res),
        "</section>",
        '<section id="errata"><h2>Errata of the printed equations</h2>', _errata_section(),
        "</section>",
        '<section id="provenance"><h2>Provenance</h2>', _provenance_section(res), "</section>",
    ]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>Cross-validation report: {_esc(suite)}</title><style>{CSS}</style></head>"
            "<body>" + "\n".join(body) + "</body></html>\n")
    md = [f"# Cross-validation report: {suite}", "",
          f"{len(res.cases)} cases; simulators: {', '.join(sims)}. Full report: {REPORT_NAME}.", "",
          "## Headline", "", *headline_md, "",
          "## Summary of all cases (max angle error vs exact, rad)", "", *summary_md, "",
          *report_damped.summary_md(res), *report_chain.summary_md(res)]
    if res.missing:
        md += [f"Missing from the results: {', '.join(res.missing)}.", ""]
    return page, "\n".join(md)


def build_report(results_dir, out=None) -> Path:
    """Write ``report.html`` (or ``out``) and ``summary.md`` beside it; returns the HTML path."""
    res = load_results(results_dir)
    page, md = render(res)
    out_path = Path(out) if out is not None else res.root / REPORT_NAME
    if out_path.suffix.lower() not in (".html", ".htm"):
        raise ParameterError("out", str(out_path), "must be a file name ending in .html")
    atomic_write(out_path, lambda fh: fh.write(page.encode("utf-8")), mode="wb")
    atomic_write(out_path.with_name(SUMMARY_NAME), lambda fh: fh.write(md.encode("utf-8")),
                 mode="wb")
    return out_path
