"""Errata of the printed equations: reference/ERRATA.md (written by the derivation) as HTML,
its formulas typeset as MathML; the set-up visible, each erratum a closed block titled by
its heading."""

from __future__ import annotations

import re
from pathlib import Path

from crossval.report.markup import details, inline_html, markdown_to_html
from crossval.results import Results

#: the errata of the paper's printed equations (written by ``crossval errata --write``)
ERRATA_PATH = Path(__file__).resolve().parents[3] / "reference" / "ERRATA.md"
#: the modules the section's HTML is made from (their source and ERRATA.md's text key the
#: disk cache, ``crossval.report.html_cache``: made once per machine)
ERRATA_MODULES = ("crossval.report.markup", "crossval.report.mathml",
                  "crossval.report.sections.errata")


def split(md: str) -> tuple[str, list[tuple[str, str]]]:
    """(text before the first erratum, [(heading, body)] of every ``## E<n>.`` section)."""
    parts = re.split(r"(?m)^##\s+(E\d+\..*)$", md)
    intro, rest = parts[0], parts[1:]
    return intro, [(rest[i].strip(), rest[i + 1]) for i in range(0, len(rest) - 1, 2)]


def render(res: Results) -> str:
    if not ERRATA_PATH.is_file():
        return ('<p class="warn">reference/ERRATA.md is missing: the errata of the paper\'s '
                "printed equations have not been written yet.</p>")
    from crossval.report import html_cache
    text = ERRATA_PATH.read_text(encoding="utf-8")
    return html_cache.cached("errata", ERRATA_MODULES, lambda: errata_html(text),
                             data=text.encode("utf-8"))


def errata_html(text: str) -> str:
    """The section's HTML made from the text of ERRATA.md (its formulas typeset by SymPy's
    MathML printer: SymPy's import is most of the time)."""
    intro, errata = split(text)
    intro = re.sub(r"(?m)^#\s+.*$", "", intro, count=1)  # the file's title: the section's h2
    out = [markdown_to_html(intro, heading_offset=2, math=True)]
    out += [details(f"<strong>{inline_html(head)}</strong>",
                    markdown_to_html(body, heading_offset=2, math=True), cls="erratum")
            for head, body in errata]
    return "".join(out)
