"""HTML building blocks of the report: the one number formatter, escaping, table cells,
embedded figures (base64 PNG), and a small Markdown subset (what ERRATA.md uses) to HTML."""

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


_LIST_ITEM = re.compile(r"^(\s*)([-*+]|\d+[.)])\s+(.*)$")


def _code_block(lines: list[str], i: int) -> tuple[str, int]:
    j = i + 1
    code = []
    while j < len(lines) and not lines[j].strip().startswith("```"):
        code.append(lines[j])
        j += 1
    return f"<pre>{html.escape(chr(10).join(code))}</pre>", j + 1


def _table_block(lines: list[str], i: int) -> tuple[str, int]:
    head = _table_row(lines[i].strip())
    rows = []
    j = i + 2
    while j < len(lines) and lines[j].strip().startswith("|"):
        rows.append(_table_row(lines[j]))
        j += 1
    th = "".join(f"<th>{inline_html(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{inline_html(c)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return (f'<div class="scroll" style="overflow-x:auto"><table class="md">'
            f"<thead><tr>{th}</tr></thead><tbody>{body}</tbody></table></div>", j)


def _list_block(lines: list[str], i: int) -> tuple[str, int]:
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
    return f"<{tag}>" + "".join(f"<li>{inline_html(it)}</li>" for it in items) + f"</{tag}>", j


def _block(lines: list[str], i: int, heading_offset: int) -> tuple[str, int] | None:
    """(HTML, next line) of the block starting at line ``i``, or None for paragraph text."""
    s = lines[i].strip()
    if s.startswith("```"):
        return _code_block(lines, i)
    m = re.match(r"^(#{1,6})\s+(.*)$", s)
    if m:
        level = min(len(m.group(1)) + heading_offset, 6)
        return f"<h{level}>{inline_html(m.group(2))}</h{level}>", i + 1
    if s.startswith("|") and i + 1 < len(lines) and re.match(r"^\|?\s*:?-{2,}", lines[i + 1].strip()):
        return _table_block(lines, i)
    if _LIST_ITEM.match(lines[i]):
        return _list_block(lines, i)
    if s.startswith(">"):
        return f"<blockquote>{inline_html(s.lstrip('> '))}</blockquote>", i + 1
    return None


def markdown_to_html(md: str, heading_offset: int = 2) -> str:
    """A small Markdown subset (what ERRATA.md uses) to HTML; tables get scroll wrappers."""
    md = re.sub(r"<!--.*?-->", "", md, flags=re.S)  # HTML comments (markers for tools)
    lines = md.splitlines()
    out: list[str] = []
    para: list[str] = []
    i = 0
    while i < len(lines):
        block = _block(lines, i, heading_offset)
        if block is not None or not lines[i].strip():
            if para:
                out.append(f"<p>{inline_html(' '.join(para))}</p>")
                para.clear()
        if block is not None:
            html_text, i = block
            out.append(html_text)
            continue
        if lines[i].strip():
            para.append(lines[i].strip())
        i += 1
    if para:
        out.append(f"<p>{inline_html(' '.join(para))}</p>")
    return "\n".join(out)


# -- HTML helpers ------------------------------------------------------------------------------
def png_img(fig, alt: str) -> str:
    from crossval.plots import figure_to_png
    data = base64.b64encode(figure_to_png(fig)).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def figure(fig, caption: str) -> str:
    return f"<figure>{png_img(fig, caption)}<figcaption>{html.escape(caption)}</figcaption></figure>"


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


