"""``crossval report``: one self-contained HTML file (plus ``summary.md``) from stored results.

Reads a results folder through ``crossval.results.load_results`` (rows as stored, studies
as typed records), and writes ``report.html`` and ``summary.md`` beside them, atomically.
Nothing is simulated here: every number shown is read from the stored results, or
(linear stability, the column drawing) computed from the closed-form functions of
``reference.stability`` / ``models.column``.

One job per module:

    crossval/report/__init__.py   the page: title, contents, sections, summary.md; build_report
    crossval/report/sections/     one module per section, and the ONE list SECTIONS
    crossval/report/data.py       data assembly: analyses of the stored numbers
    crossval/report/markup.py     the number formatter, HTML helpers, Markdown to HTML
    crossval/report/style.py      the inline CSS

Adding a report section = its own module in ``crossval/report/sections/`` + one line in
``crossval.report.sections.SECTIONS`` (see that module's docstring).

The page opens with the answer (``sections/answer.py``: four plain statements, one figure,
the headline figures) and the column's motion (``crossval.report.player``); everything
longer sits in closed ``<details>`` blocks with a one-line summary, every table in its own
scroll box and every table of more than ``markup.COLLAPSE_ROWS`` rows collapsed
(``markup.tidy_tables``).

The HTML has no external reference of any kind (images are base64 PNG data URIs, the
style sheet and the few lines of script are inline, equations are MathML), reads offline,
reflows from phone to desktop width and has a print style sheet.
"""

from __future__ import annotations

from pathlib import Path

from crossval.report.data import NOT_RUN
from crossval.report.markup import esc, fmt, inline_html, markdown_to_html, tidy_tables
from crossval.report.sections import SECTIONS, Section
from crossval.report.style import CSS
from crossval.results import Results, load_results
from models.column import ParameterError
from models.trajectory import atomic_write

__all__ = ["build_report", "render", "load_results", "fmt", "inline_html", "markdown_to_html",
           "NOT_RUN", "SECTIONS", "Section", "REPORT_NAME", "SUMMARY_NAME"]

REPORT_NAME = "report.html"
SUMMARY_NAME = "summary.md"


def _suite_name(res: Results) -> str:
    suite = res.run.get("suite") or res.root.name
    return suite.get("name", res.root.name) if isinstance(suite, dict) else str(suite)


def _unfinished(res: Results) -> list[str]:
    """One sentence per study this run ended in a status other than ok (run.json), with
    its message: what this run measured, never an earlier run's result in its place."""
    return [f"[{kind}] did not finish (status {status}{': ' + message if message else ''})."
            for kind, (status, message) in res.unfinished.items()]


def _intro(res: Results, suite: str) -> str:
    missing = (f'<p class="warn">Missing from the results: {esc(", ".join(res.missing))}.</p>'
               if res.missing else "")
    missing += "".join(f'<p class="warn">{esc(line)}</p>' for line in _unfinished(res))
    return ("<h1>Beck's column under a follower force: is the paper's Eq. (41) right?</h1>"
            f'<p class="note sub">Cross-validation report, suite {esc(suite)}, '
            f"{len(res.cases)} cases. F_fl: the flutter load; a: the initial amplitude.</p>\n"
            + missing)


def _conventions(res: Results) -> str:
    return ('<p class="note">Models and engines: ' + esc(", ".join(res.simulators()))
            + ". Angles are the paper's absolute angles q1, q2 of the bars from the vertical "
            "(rad); f = FL/k, γ = mgL/k, τ = t·sqrt(k/(mL²)). Errors are maximum angle "
            "differences (rad) over the run unless stated. Every block below opens with a "
            "click.</p>")


def _nav(res: Results) -> str:
    return ('<nav><h2 class="contents">Contents</h2><ul>'
            + "".join(f'<li><a href="#{s.id}">{esc(s.title)}</a></li>'
                      for s in SECTIONS if s.shown(res)) + "</ul></nav>")


#: opens the closed blocks around the target of an in-page link (#case-…)
OPEN_TARGET_JS = ("(function(){function o(){var e=location.hash&&document.getElementById("
                  "decodeURIComponent(location.hash.slice(1)));for(;e;e=e.parentElement)"
                  "if(e.tagName==='DETAILS')e.open=true;}window.addEventListener('hashchange',o);"
                  "o();})();")


def render(res: Results) -> tuple[str, str]:
    """(HTML page, Markdown summary) of the results."""
    suite = _suite_name(res)
    body = [_intro(res, suite)]
    shown = [s for s in SECTIONS if s.shown(res)]
    for i, s in enumerate(shown):
        body.append(f'<section id="{s.id}"><h2>{esc(s.title)}</h2>'
                    f"{tidy_tables(s.render(res))}</section>")
        if i == 1 or (i == 0 and len(shown) == 1):
            body.append(_nav(res) + _conventions(res))
    body.append(f"<script>{OPEN_TARGET_JS}</script>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>Cross-validation report: {esc(suite)}</title><style>{CSS}</style></head>"
            "<body>" + "\n".join(body) + "</body></html>\n")
    md = [f"# Cross-validation report: {suite}", "",
          f"{len(res.cases)} cases; simulators: {', '.join(res.simulators())}. "
          f"Full report: {REPORT_NAME}.", ""]
    for s in SECTIONS:
        if s.markdown is not None and s.shown(res):
            md += [f"## {s.title}", "", *s.markdown(res), ""]
    if res.missing:
        md += [f"Missing from the results: {', '.join(res.missing)}.", ""]
    for line in _unfinished(res):
        md += [line, ""]
    return page, "\n".join(md)


def build_report(results_dir, out=None) -> Path:
    """Write ``report.html`` (or ``out``) and ``summary.md`` beside it; returns the HTML path."""
    res = load_results(results_dir)
    out_path = Path(out) if out is not None else res.root / REPORT_NAME
    if out_path.suffix.lower() not in (".html", ".htm"):
        raise ParameterError("out", str(out_path), "must be a file name ending in .html")
    page, md = render(res)
    atomic_write(out_path, lambda fh: fh.write(page.encode("utf-8")), mode="wb")
    atomic_write(out_path.with_name(SUMMARY_NAME), lambda fh: fh.write(md.encode("utf-8")),
                 mode="wb")
    return out_path
