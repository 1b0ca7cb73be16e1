"""The standalone "Beyond flutter" page: the post-flutter study's section and the maps'
section of the report (``crossval.report.sections.postflutter`` and ``.maps``), rendered
from a reports folder's ``postflutter/`` and ``maps/<plane>/`` sub-folders.

``render(reports_dir)`` -> (html, markdown); ``python -m crossval.postflutter.section
[--reports DIR] [--out FILE.html]`` writes the page.
"""

from __future__ import annotations

from pathlib import Path

from crossval.report.sections import maps as maps_section
from crossval.report.sections import postflutter as postflutter_section
from models.trajectory import atomic_write

STUDY_DIR = postflutter_section.STUDY_DIR
MAPS_DIR = maps_section.MAPS_DIR
TITLE = "Beyond flutter: long runs and dynamic stability maps"


def render(root: str | Path = "reports", figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) of both sections from the reports folder ``root``."""
    root = Path(root)
    h1, m1 = postflutter_section.render_dir(root / STUDY_DIR, figures)
    h2, m2 = maps_section.render_dir(root / MAPS_DIR, figures)
    return h1 + "\n" + h2, "\n".join(m for m in (m1, m2) if m)


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m crossval.postflutter.section")
    ap.add_argument("--reports", default="reports")
    ap.add_argument("--out", default=str(Path("reports") / STUDY_DIR / "postflutter.html"))
    a = ap.parse_args(argv)
    html_body, _ = render(a.reports)
    page = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Beyond "
            f"flutter</title></head><body><h2>{TITLE}</h2>" + html_body + "</body></html>\n")
    atomic_write(Path(a.out), lambda fh: fh.write(page))
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
