"""The report as a reader sees it: rendered in headless Chromium (Debian's ``chromium`` driven
by Playwright for Python) at a desktop and a phone width, measured and photographed.

``check_page(path, screenshot_dir)`` opens one report at each width of ``VIEWPORTS`` (in a
browser of its own, or in one ``open_browser()`` shared by several reports) and returns one
``PageCheck`` per width: console errors, images that did not load, the page's
width and height with every ``<details>`` closed, whether the motion player advances its
frame when played, and where the first-screen summary sits; ``PageCheck.problems()`` names
what a reader would see wrong. ``crossval report RESULTS_DIR --browser`` does it for the
report it writes (``check_report``) and writes the first-screen screenshots beside it
(``first-screen-1280.png``, ``first-screen-390.png``).

Chromium is looked for as ``chromium`` on the PATH (Debian: ``apt-get install chromium``);
Playwright's own browser download is never used.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

#: (width, height) in CSS px: a desktop window and a phone
VIEWPORTS = ((1280, 800), (390, 844))
#: flags for a sandboxed container with no network, no GPU, no first-run or update traffic
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync")
#: how long the player is left playing before its frame is read (ms): 0.6 s at 25 frames/s
#: is ~15 frames, so a working player has advanced by far more than one
PLAY_MS = 600
SCREENSHOT = "first-screen-{width}.png"


def find_chromium() -> str | None:
    """The Chromium executable, or None when it (or Playwright) is not installed."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return None
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else None


@dataclass(frozen=True)
class PageCheck:
    """One report at one viewport (px)."""

    page: str
    width: int
    viewport_height: int
    page_height: int            # scroll height with every <details> closed
    page_width: int             # scroll width of the page
    console_errors: tuple[str, ...]
    broken_images: tuple[str, ...]
    images: int
    details: int
    player_frames: tuple[int, int] | None   # data-frame before and after playing; None: no player
    summary_top: float | None   # of the first-screen summary's text (px from the top)
    summary_bottom: float | None
    screenshot: str | None = None
    file_bytes: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def screens(self) -> float:
        return self.page_height / self.viewport_height

    def as_dict(self) -> dict:
        return asdict(self)

    def problems(self, require_player: bool = True) -> list[str]:
        """What a reader would see wrong, one line each (empty: nothing)."""
        out = [f"console error: {e}" for e in self.console_errors]
        out += [f"image did not load: {s}" for s in self.broken_images]
        if self.page_width > self.width:
            out.append(f"page scrolls sideways: {self.page_width} px wide at {self.width} px")
        if self.player_frames is None:
            if require_player:
                out.append("no motion player on the page")
        elif self.player_frames[1] <= self.player_frames[0]:
            out.append(f"the player did not advance when played: frame {self.player_frames}")
        if self.summary_top is None:
            out.append("no first-screen summary (#answer) on the page")
        elif self.summary_top >= self.viewport_height:
            out.append(f"the summary starts below the first screen ({self.summary_top:.0f} px)")
        return out


_MEASURE = """() => {
  document.querySelectorAll('details').forEach(d => d.open = false);
  const imgs = Array.from(document.images);
  const a = document.querySelector('#answer .answer-text');
  const r = a ? a.getBoundingClientRect() : null;
  return {height: document.documentElement.scrollHeight,
          width: document.documentElement.scrollWidth,
          images: imgs.length,
          broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt || i.src.slice(0, 40)),
          details: document.querySelectorAll('details').length,
          top: r ? r.top + window.scrollY : null, bottom: r ? r.bottom + window.scrollY : null};
}"""


def _player(page) -> tuple[int, int] | None:
    if page.query_selector("#player .pl-play") is None:
        return None
    before = int(page.get_attribute("#player", "data-frame") or 0)
    page.click("#player .pl-play")
    page.wait_for_timeout(PLAY_MS)
    after = int(page.get_attribute("#player", "data-frame") or 0)
    page.click("#player .pl-play")  # pause again
    return before, after


@contextlib.contextmanager
def open_browser(executable: str | None = None):
    """Headless Chromium (a persistent context on a throw-away profile) for ``check_page``:
    ``with open_browser() as b: check_page(a, browser=b); check_page(c, browser=b)`` starts
    Playwright and the browser once for several reports (starting them is seconds)."""
    from playwright.sync_api import sync_playwright

    exe = executable or find_chromium()
    if exe is None:
        raise RuntimeError("chromium is not installed (apt-get install chromium) or "
                           "playwright is missing (pip install playwright)")
    with tempfile.TemporaryDirectory(prefix="crossval-chromium-") as profile, \
            sync_playwright() as pw:
        ctx_browser = pw.chromium.launch_persistent_context(
            profile, executable_path=exe, args=list(CHROMIUM_ARGS), headless=True,
            viewport={"width": VIEWPORTS[0][0], "height": VIEWPORTS[0][1]})
        try:
            yield ctx_browser
        finally:
            ctx_browser.close()


def check_page(path, screenshot_dir=None, executable: str | None = None,
               browser=None) -> list[PageCheck]:
    """Render the report at ``path`` at every viewport of ``VIEWPORTS``; screenshots of the
    first screen go to ``screenshot_dir`` (``SCREENSHOT``) when given. ``browser``: one of
    ``open_browser`` (default: a browser of its own, started and closed here); each width
    is a new page of it."""
    if browser is None:
        with open_browser(executable) as own:
            return check_page(path, screenshot_dir, browser=own)
    path = Path(path).resolve()
    out = []
    for width, height in VIEWPORTS:
        page = browser.new_page()
        page.set_viewport_size({"width": width, "height": height})
        errors: list[str] = []
        page.on("console", lambda m, e=errors: e.append(m.text) if m.type == "error"
                else None)
        page.on("pageerror", lambda exc, e=errors: e.append(str(exc)))
        page.goto(path.as_uri(), wait_until="load")
        shot = None
        if screenshot_dir is not None:
            from crossval.paths import safe_atomic_write
            Path(screenshot_dir).mkdir(parents=True, exist_ok=True)
            shot = str(Path(screenshot_dir) / SCREENSHOT.format(width=width))
            png = page.screenshot()
            safe_atomic_write(shot, lambda fh, b=png: fh.write(b), mode="wb")
        m = page.evaluate(_MEASURE)
        frames = _player(page)
        out.append(PageCheck(
            page=path.name, width=width, viewport_height=height,
            page_height=int(m["height"]), page_width=int(m["width"]),
            console_errors=tuple(errors), broken_images=tuple(m["broken"]),
            images=int(m["images"]), details=int(m["details"]), player_frames=frames,
            summary_top=m["top"], summary_bottom=m["bottom"], screenshot=shot,
            file_bytes=path.stat().st_size))
        page.close()
    return out


def check_report(report, screenshot_dir=None) -> tuple[list[str], int]:
    """``check_page`` of one report: one line per viewport (its measurements and what a
    reader would see wrong) and the number of problems."""
    lines, bad = [], 0
    for c in check_page(report, screenshot_dir=screenshot_dir):
        probs = c.problems()
        bad += len(probs)
        lines.append(f"{Path(report).name} at {c.width} px: {c.page_height} px tall with every "
                     f"block closed ({c.screens:.1f} screens of {c.viewport_height} px), "
                     f"{c.page_width} px wide, {c.file_bytes} bytes, {c.images} images, "
                     f"{c.details} closed blocks, player frames {c.player_frames}, summary "
                     f"text at {c.summary_top}-{c.summary_bottom} px; "
                     + ("; ".join(probs) if probs else "no problems"))
    return lines, bad
