"""The committed reports as a reader opens them: headless Chromium (Debian's ``chromium``,
driven by Playwright) at a desktop (1280 px) and a phone (390 px) width.

What a reader must find (``crossval.report.browser.PageCheck.problems``): no console error,
every image loaded, no sideways scroll of the page (wide tables and figures scroll in their
own boxes), the motion player advancing when played, the answer on the first screen; and,
with every block closed, a page of at most ``MAX_SCREENS`` screens at 1280 px. The
screenshots of the first screen at both widths are written under the test's results folder.
A fresh report of a small suite is checked the same way in tests/test_report.py.
"""

from pathlib import Path

import pytest

from crossval.report import browser

REPO = Path(__file__).resolve().parents[1]
#: the page a reader scrolls, every block closed, at 1280 x 800 px: at most this many screens
MAX_SCREENS = 12
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.fixture(scope="module")
def checked(chromium, tmp_path_factory):
    """{report folder: [PageCheck per width]} of the committed default and N-link reports."""
    out = {}
    with browser.open_browser(chromium) as b:   # one browser start for both reports
        for folder in ("default", "chain"):
            page = REPO / "reports" / folder / "report.html"
            assert page.is_file(), f"{page} is not committed"
            out[folder] = browser.check_page(page, tmp_path_factory.mktemp(folder), browser=b)
    return out


@pytest.mark.parametrize("folder", ["default", "chain"])
def test_committed_report_reads_well_at_desktop_and_phone_width(checked, folder):
    checks = checked[folder]
    assert [c.width for c in checks] == [w for w, _ in browser.VIEWPORTS]
    for c in checks:
        assert not c.problems(), (folder, c.width, c.problems())
        assert c.images > 0, (folder, c.width)
        # the first screen shows the whole summary at desktop width; on a phone it starts there
        if c.width >= 1000:
            assert c.summary_bottom <= c.viewport_height, (folder, c.summary_bottom)


def test_default_report_with_every_block_closed_is_at_most_twelve_screens(checked):
    desk = next(c for c in checked["default"] if c.width == 1280)
    assert desk.details >= 10, "the details are not in closed blocks"
    assert desk.screens <= MAX_SCREENS, f"{desk.page_height} px = {desk.screens:.1f} screens"


def test_first_screen_screenshots_are_written_at_both_widths(checked):
    for c in checked["default"]:
        assert c.screenshot and Path(c.screenshot).name == f"first-screen-{c.width}.png"
        assert _png_size(Path(c.screenshot)) == (c.width, c.viewport_height)


def test_committed_first_screen_screenshots_are_the_viewport_size():
    for width, height in browser.VIEWPORTS:
        shot = REPO / "reports" / "default" / browser.SCREENSHOT.format(width=width)
        assert shot.is_file(), f"{shot} is not committed"
        assert _png_size(shot) == (width, height)


def test_problems_name_what_a_reader_would_see():
    good = browser.PageCheck("r.html", 390, 844, 3000, 390, (), (), 3, 12, (0, 14), 100.0, 700.0)
    assert good.problems() == []
    bad = browser.PageCheck("r.html", 390, 844, 3000, 2412, ("boom",), ("fig",), 3, 0, (4, 4),
                            900.0, 1000.0)
    text = "\n".join(bad.problems())
    for needle in ("console error: boom", "image did not load: fig", "2412 px wide",
                   "did not advance", "below the first screen"):
        assert needle in text, needle
    assert "no motion player" in "\n".join(
        browser.PageCheck("r.html", 390, 844, 1, 390, (), (), 0, 0, None, 0.0, 1.0).problems())
