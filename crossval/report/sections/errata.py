"""Errata of the printed equations: reference/ERRATA.md (written by the derivation) as HTML."""

from __future__ import annotations

from pathlib import Path

from crossval.report.markup import markdown_to_html
from crossval.results import Results

#: the errata of the paper's printed equations (written by ``python -m reference.derivation
#: --write-errata``)
ERRATA_PATH = Path(__file__).resolve().parents[3] / "reference" / "ERRATA.md"


def render(res: Results) -> str:
    if not ERRATA_PATH.is_file():
        return ('<p class="warn">reference/ERRATA.md is missing: the errata of the paper\'s '
                "printed equations have not been written yet.</p>")
    return markdown_to_html(ERRATA_PATH.read_text(encoding="utf-8"), heading_offset=2)
