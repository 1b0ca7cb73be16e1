"""The "Beyond flutter" sections together: the post-flutter study's section and the maps'
section of the report (``crossval.report.sections.postflutter`` and ``.maps``), rendered
from a reports folder's ``postflutter/`` (the results folder of ``crossval run
postflutter``) and ``maps/<plane>/`` sub-folders.

``render(reports_dir)`` -> (html, markdown). The report of a results folder holding the
studies (``crossval report``) renders the same sections.
"""

from __future__ import annotations

from pathlib import Path

from crossval.report.sections import maps as maps_section
from crossval.report.sections import postflutter as postflutter_section

STUDY_DIR = Path("postflutter")
MAPS_DIR = maps_section.MAPS_DIR
TITLE = "Beyond flutter: long runs and dynamic stability maps"


def _study(folder: Path, figures: bool) -> tuple[str, str]:
    """The post-flutter half from the results folder ``folder`` (validated on read)."""
    from crossval.results import RUN_JSON, load_results
    if not (folder / RUN_JSON).is_file():
        return (f'<p class="note">No post-flutter study in {folder.name} (run <code>crossval '
                "run postflutter</code>).</p>", "")
    res = load_results(folder)
    if not res.asked("postflutter"):
        return f'<p class="note">{folder.name} holds no post-flutter study.</p>', ""
    return (postflutter_section.body(res) if figures else "",
            "\n".join(postflutter_section.markdown(res)))


def render(root: str | Path = "reports", figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) of both sections from the reports folder ``root``."""
    root = Path(root)
    h1, m1 = _study(root / STUDY_DIR, figures)
    h2, m2 = maps_section.render_dir(root / MAPS_DIR, figures)
    return h1 + "\n" + h2, "\n".join(m for m in (m1, m2) if m)
