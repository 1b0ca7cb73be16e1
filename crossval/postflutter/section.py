"""The "Beyond flutter" sections together: the post-flutter study's section and the maps'
section of the report (``crossval.report.sections.postflutter`` and ``.maps``), rendered
from a reports folder's ``postflutter/`` and ``maps/<plane>/`` sub-folders.

``render(reports_dir)`` -> (html, markdown). The report of a results folder holding the
studies (``crossval report``) renders the same sections.
"""

from __future__ import annotations

from pathlib import Path

from crossval.report.sections import maps as maps_section
from crossval.report.sections import postflutter as postflutter_section

STUDY_DIR = postflutter_section.STUDY_DIR
MAPS_DIR = maps_section.MAPS_DIR
TITLE = "Beyond flutter: long runs and dynamic stability maps"


def render(root: str | Path = "reports", figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) of both sections from the reports folder ``root``."""
    root = Path(root)
    h1, m1 = postflutter_section.render_dir(root / STUDY_DIR, figures)
    h2, m2 = maps_section.render_dir(root / MAPS_DIR, figures)
    return h1 + "\n" + h2, "\n".join(m for m in (m1, m2) if m)
