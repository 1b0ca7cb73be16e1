"""HTML building blocks of the report: the one number formatter, escaping, table cells,
embedded figures (base64 PNG), collapsible blocks and tables, settings and counts in words,
and a small Markdown subset (what ERRATA.md uses) to HTML."""

from __future__ import annotations

import base64
import html
import math
import re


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



def order_text(p) -> str:
    """An order of convergence: 2 decimals (n/a when undefined)."""
    return "n/a" if p is None or not math.isfinite(float(p)) else f"{float(p):.2f}"


# -- Markdown (ERRATA.md) to HTML: headings, paragraphs, lists, tables, code ----------------
#: emphasis only where it opens after a non-word character and closes before one, so that
#: formulas such as L*g*m*q1**4/8 outside code spans stay as they are
_INLINE = [
    (re.compile(r"(?<![\w*])\*\*(?=\S)(.+?)(?<=\S)\*\*(?![\w*])"), r"<strong>\1</strong>"),
    (re.compile(r"(?<![\w*])\*(?=[^\s*])(.+?)(?<=[^\s*])\*(?![\w*])"), r"<em>\1</em>"),
    (re.compile(r"(?<![\w])_(?=\S)(.+?)(?<=\S)_(?!\w)"), r"<em>\1</em>"),
]


def inline_html(text: str, math: bool = False) -> str:
    """Escape, then code spans, bold, italics; links keep their text only (no href).
    ``math``: a code span that is a formula (``crossval.report.mathml.formula``) is typeset."""
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for p in parts:
        if len(p) >= 2 and p.startswith("`") and p.endswith("`"):
            ml = None
            if math:
                from crossval.report.mathml import formula
                ml = formula(p[1:-1])
            out.append(ml if ml is not None else f"<code>{html.escape(p[1:-1])}</code>")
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


_LIST_ITEM = re.compile(r"^(\s*)([-*+]|\d+[.)])\s+(.*)$")


def _code_block(lines: list[str], i: int) -> tuple[str, int]:
    j = i + 1
    code = []
    while j < len(lines) and not lines[j].strip().startswith("```"):
        code.append(lines[j])
        j += 1
    return f"<pre>{html.escape(chr(10).join(code))}</pre>", j + 1


def _table_block(lines: list[str], i: int, math: bool = False) -> tuple[str, int]:
    head = _table_row(lines[i].strip())
    rows = []
    j = i + 2
    while j < len(lines) and lines[j].strip().startswith("|"):
        rows.append(_table_row(lines[j]))
        j += 1
    th = "".join(f"<th>{inline_html(c, math)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{inline_html(c, math)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return (f'<div class="scroll" style="overflow-x:auto"><table class="md">'
            f"<thead><tr>{th}</tr></thead><tbody>{body}</tbody></table></div>", j)


def _list_block(lines: list[str], i: int, math: bool = False) -> tuple[str, int]:
    tag = "ol" if _LIST_ITEM.match(lines[i]).group(2)[0].isdigit() else "ul"
    items = []
    j = i
    while j < len(lines):
        mm = _LIST_ITEM.match(lines[j])
        if mm:
            items.append(mm.group(3))
        elif lines[j].strip() and lines[j].startswith((" ", "\t")) and items:
            items[-1] += " " + lines[j].strip()
        else:
            break
        j += 1
    return f"<{tag}>" + "".join(f"<li>{inline_html(it, math)}</li>" for it in items) + f"</{tag}>", j


def _block(lines: list[str], i: int, heading_offset: int,
           math: bool = False) -> tuple[str, int] | None:
    """(HTML, next line) of the block starting at line ``i``, or None for paragraph text."""
    s = lines[i].strip()
    if s.startswith("```"):
        return _code_block(lines, i)
    m = re.match(r"^(#{1,6})\s+(.*)$", s)
    if m:
        level = min(len(m.group(1)) + heading_offset, 6)
        return f"<h{level}>{inline_html(m.group(2))}</h{level}>", i + 1
    if s.startswith("|") and i + 1 < len(lines) and re.match(r"^\|?\s*:?-{2,}", lines[i + 1].strip()):
        return _table_block(lines, i, math)
    if _LIST_ITEM.match(lines[i]):
        return _list_block(lines, i, math)
    if s.startswith(">"):
        return f"<blockquote>{inline_html(s.lstrip('> '))}</blockquote>", i + 1
    return None


def markdown_to_html(md: str, heading_offset: int = 2, math: bool = False) -> str:
    """A small Markdown subset (what ERRATA.md uses) to HTML; tables get scroll wrappers;
    ``math``: formulas in code spans typeset as MathML."""
    md = re.sub(r"<!--.*?-->", "", md, flags=re.S)  # HTML comments (markers for tools)
    lines = md.splitlines()
    out: list[str] = []
    para: list[str] = []
    i = 0
    while i < len(lines):
        block = _block(lines, i, heading_offset, math)
        if block is not None or not lines[i].strip():
            if para:
                out.append(f"<p>{inline_html(' '.join(para), math)}</p>")
                para.clear()
        if block is not None:
            html_text, i = block
            out.append(html_text)
            continue
        if lines[i].strip():
            para.append(lines[i].strip())
        i += 1
    if para:
        out.append(f"<p>{inline_html(' '.join(para), math)}</p>")
    return "\n".join(out)


# -- HTML helpers ------------------------------------------------------------------------------
def png_img(fig, alt: str, dpi: int | None = None) -> str:
    from crossval.plots import DPI, figure_to_png
    data = base64.b64encode(figure_to_png(fig, dpi or DPI)).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def figure(fig, caption: str) -> str:
    return f"<figure>{png_img(fig, caption)}<figcaption>{html.escape(caption)}</figcaption></figure>"


def sig(v, digits: int = 4) -> str:
    """``digits`` significant digits (``%g``); "–" for None, "" or a non-finite number; a
    non-number is escaped as it is (the post-flutter and map sections' tables)."""
    if v is None or v == "" or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    try:
        return f"{float(v):.{digits}g}"
    except (TypeError, ValueError):
        return html.escape(str(v))


def lazy_figure(make, caption: str, figures: bool = True) -> str:
    """``figure(make(), caption)``; nothing at all (the figure not even drawn) when
    ``figures`` is off (summary.md needs the text only)."""
    if not figures:
        return ""
    from crossval.plots import figure_to_png
    data = base64.b64encode(figure_to_png(make())).decode()
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def scroll(table_html: str) -> str:
    return f'<div class="scroll" style="overflow-x:auto">{table_html}</div>'


def esc(x) -> str:
    return html.escape(str(x))


def num_td(value, case=None, a=None, b=None, metric=None, cls="") -> str:
    attrs = ""
    if metric is not None:
        attrs = (f' data-case="{esc(case)}" data-a="{esc(a)}" data-b="{esc(b)}"'
                 f' data-metric="{esc(metric)}"')
    c = f' class="{cls}"' if cls else ""
    return f"<td{attrs}{c}>{fmt(value)}</td>"




# -- collapsible blocks and tables -------------------------------------------------------------
#: a table with more body rows than this is shown collapsed (a closed ``<details>``)
COLLAPSE_ROWS = 15


def details(summary: str, body: str, cls: str = "") -> str:
    """A block closed by default: ``summary`` (HTML, one line) is what the reader sees."""
    c = f' class="{cls}"' if cls else ""
    return f"<details{c}><summary>{summary}</summary>{body}</details>"


def count_rows(table_html: str) -> int:
    """Body rows of a table (rows of ``<tbody>``; every ``<tr>`` if it has none)."""
    body = table_html.split("<tbody>", 1)[1] if "<tbody>" in table_html else table_html
    return body.count("<tr")


def table_block(table_html: str, what: str, limit: int = COLLAPSE_ROWS) -> str:
    """A table in its own horizontal scroll box; collapsed behind "``what`` (N rows)" when it
    has more than ``limit`` body rows."""
    n = count_rows(table_html)
    box = scroll(table_html)
    if n <= limit:
        return box
    return details(f"{esc(what)} ({n} rows)", box, cls="table")


# -- settings and counts written as words (never JSON or dict text) -----------------------------
_UNITS = {"dt": " s", "dt_out": " s", "t_end": " s", "atol": "", "rtol": ""}


def _setting_value(key: str, v) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    return f"{v:g}{_UNITS.get(key, '')}"


def settings_text(settings) -> str:
    """Run settings in words: ``{"fine": {"dt": 1e-3}, "coarse": {"dt": 2e-3}}`` ->
    ``dt 0.001 s / 0.002 s``; a flat ``{"rtol": 1e-8}`` -> ``rtol 1e-08``."""
    if not isinstance(settings, dict) or not settings:
        return "–" if not settings else str(settings)
    if all(isinstance(v, dict) for v in settings.values()):
        levels = list(settings.values())
        keys = list(dict.fromkeys(k for lv in levels for k in lv))
        return ", ".join(f"{k} " + " / ".join(_setting_value(k, lv.get(k, "–")) for lv in levels)
                         for k in keys)
    return ", ".join(f"{k} {_setting_value(k, v)}" for k, v in settings.items())


def counts_text(counts: dict, unit: str = "") -> str:
    """``{"a -> b": 3, "c -> d": 1}`` -> ``3 a → b, 1 c → d`` (largest first)."""
    items = sorted(counts.items(), key=lambda kv: -kv[1])
    u = f" {unit}" if unit else ""
    return ", ".join(f"{v}{u} {str(k).replace('->', '→')}" for k, v in items)


_TABLE = re.compile(r"<table\b.*?</table>", re.S)
_SCROLL_OPEN = '<div class="scroll" style="overflow-x:auto">'
_HEAD_CELL = re.compile(r"<th\b[^>]*>(.*?)</th>", re.S)


def _table_what(table_html: str) -> str:
    """'a table of case, ζ1, ζ2, …' from the first header cells (tags stripped)."""
    heads = [re.sub(r"<[^>]+>", "", h).strip() for h in _HEAD_CELL.findall(table_html)[:4]]
    heads = [html.unescape(h) for h in heads if h]
    return "Table of " + ", ".join(heads) + (" …" if len(heads) == 4 else "") if heads else "Table"


def tidy_tables(page: str, limit: int = COLLAPSE_ROWS) -> str:
    """Every table in its own scroll box, and every table of more than ``limit`` rows that is
    not already inside a ``<details>`` collapsed behind a one-line summary."""
    out, pos = [], 0
    for m in _TABLE.finditer(page):
        start, end = m.start(), m.end()
        if start < pos:
            continue
        before = page[:start]
        wrapped = before.endswith(_SCROLL_OPEN) and page.startswith("</div>", end)
        if wrapped:
            start, end = start - len(_SCROLL_OPEN), end + len("</div>")
        block = page[start:end] if wrapped else scroll(m.group(0))
        depth = before.count("<details") - before.count("</details>")
        tbl = m.group(0)
        n = count_rows(tbl) - (0 if "<tbody>" in tbl else 1)
        if depth == 0 and n > limit:
            block = details(f"{esc(_table_what(tbl))} ({n} rows)", block, cls="table")
        out.append(page[pos:start])
        out.append(block)
        pos = end
    out.append(page[pos:])
    return "".join(out)
