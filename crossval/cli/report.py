"""``crossval report``: one self-contained HTML file (+ summary.md) from stored results."""

from __future__ import annotations

import contextlib
from pathlib import Path

from crossval.cli.common import UsageError, writable
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = "render a results directory as one self-contained HTML file plus summary.md"


def add_arguments(s) -> None:
    s.add_argument("results_dir", nargs="?", default="reports/default", metavar="RESULTS_DIR",
                   help="directory written by `crossval run` (default: reports/default)")
    s.add_argument("--out", metavar="FILE.html", help="HTML file to write (default: "
                   "RESULTS_DIR/report.html); summary.md is written beside it")
    s.add_argument("--browser", action="store_true", help="then open the report in headless "
                   "Chromium at a desktop and a phone width: print what a reader sees (size, "
                   "images, the player, the first screen), write the first-screen screenshots "
                   "beside it, exit 1 if a reader would see a problem (needs chromium and "
                   "playwright)")


def run(args) -> int:
    from crossval.records import RecordError
    from crossval.report import SUMMARY_NAME, build_report

    html = Path(args.out) if args.out else Path(args.results_dir) / "report.html"
    writable("file", "--out" if args.out else "report", html)
    writable("file", "summary", html.with_name(SUMMARY_NAME))
    if args.browser:
        from crossval.report.browser import SCREENSHOT, VIEWPORTS
        for width, _ in VIEWPORTS:
            writable("file", "--browser screenshot", html.with_name(SCREENSHOT.format(width=width)))
        from crossval.report.browser import find_chromium
        if find_chromium() is None:
            raise UsageError("--browser: chromium or playwright is not installed (apt-get "
                             "install chromium; pip install playwright)")
    from crossval.integrity import FolderError, folder_lock
    from crossval.paths import refuse_unsafe
    from crossval.validate import StoredFileError
    if (Path(args.results_dir) / "run.json").is_file():
        refuse_unsafe(args.results_dir)   # a FIFO would block a reader; no link written through
    lock = (folder_lock(args.results_dir, "crossval report")
            if (Path(args.results_dir) / "run.json").is_file() else contextlib.nullcontext())
    try:
        with lock:  # not while a run is writing the folder
            path = build_report(args.results_dir, out=args.out)
    except (StoredFileError, FolderError) as exc:  # a corrupt stored file, a folder in use
        raise UsageError(str(exc)) from None
    except RecordError as exc:  # a stored study file without its declared shape: bad input
        raise UsageError(f"{args.results_dir}: {exc}") from None
    print(f"crossval: report written to {path} (summary: {path.with_name('summary.md')})")
    if args.browser:
        from crossval.report.browser import check_report
        lines, problems = check_report(path, screenshot_dir=path.parent)
        print("\n".join(lines))
        return EXIT_CHECK_FAILED if problems else EXIT_OK
    return EXIT_OK
