"""``crossval report``: one self-contained HTML file built from a results directory that the
real runner wrote for a tiny suite (analytic models, two engines on short runs, the
truncation and work-precision studies on small configs)."""

import base64
import contextlib
import csv
import io
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from crossval import report
from crossval.report.sections import errata as errata_section
from crossval.cli import main
from models.column import ParameterError

#: a number printed with 4 significant digits (``report.fmt``) is within half a unit of its
#: last digit of the stored value: relative difference <= 5e-4
PRINTED_REL = 5e-4
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

TINY_SUITE = """
name = "tiny"
description = "report test: short runs"

[defaults]
simulators = ["exact", "paper", "consistent", "linear"]
t_end = 1.5
dt_out = 0.01
max_angle = 1.5
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }
[defaults.settings.exact]
rtol = 1e-12
atol = 1e-14

[[case]]
name = "small_f050"
description = "0.05 rad, half the flutter load, with a short pybullet run"
params = { load_ratio = 0.5 }
q0 = [0.05, 0.05]
simulators = ["exact", "paper", "consistent", "linear", "pybullet", "exudyn-tree"]
t_end = 0.5

[[case]]
name = "large_g0_v"
description = "0.3 rad with an initial rate, no self-weight, exudyn-tree"
params = { g = 0.0, load_ratio = 0.75 }
q0 = [0.3, 0.0]
qdot0 = [0.0, 0.5]
simulators = ["exact", "paper", "consistent", "linear", "exudyn-tree"]

[[case]]
name = "flutter_f120"
description = "supercritical from 1e-4 rad"
params = { load_ratio = 1.2 }
q0 = [1e-4, 1e-4]
t_end = 2.5

[[checks]]
metric = "max_err"
a = "paper"
b = "exact"
max = 1e-2
cases = ["small_*", "large_*"]

# impossible on purpose: the report must name this failed check
[[checks]]
metric = "max_err"
a = "consistent"
b = "exact"
max = 1e-15
cases = ["large_*"]

[truncation]
sweep_amplitudes = [0.01, 0.03, 0.1]
gravity = [true]
t_end = 1.5
backbone_amplitudes = [0.05, 0.2]
backbone_t_end = 1.5
include_engines = false
validity_a_max = 0.3

[workprecision]
t_end = 0.5
engines = ["exudyn-tree", "pybullet"]
engine_rtols = { exudyn-tree = [1e-6, 1e-8] }
engine_dts = { pybullet = [2e-3, 1e-3] }
dop853_rtols = [1e-6, 1e-8]
radau_rtols = [1e-4, 1e-5]
rk4_dts = [0.01, 0.005]
"""


@pytest.fixture(scope="module")
def built_by_cli(tmp_path_factory, run_suite_in):
    """The tiny suite run once and its report written once, through ``crossval report
    RESULTS`` -- with ``--browser`` where chromium and playwright are installed, so that the
    browser check reads this same page instead of building it again: (results dir, report
    path, the command's exit code and stdout)."""
    from crossval.report.browser import find_chromium
    results = run_suite_in(tmp_path_factory.mktemp("tiny"), TINY_SUITE)
    argv = ["report", str(results)] + (["--browser"] if find_chromium() is not None else [])
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(argv)
    path = results / report.REPORT_NAME
    # exit 1 is the browser's verdict (test_fresh_report_reads_well_in_a_real_browser)
    assert code in (0, 1) and path.is_file(), (code, stdout.getvalue())
    return results, path, argv, code, stdout.getvalue()


@pytest.fixture(scope="module")
def built(built_by_cli):
    """(results dir, report.html) of the tiny suite."""
    return built_by_cli[:2]


class _Page(HTMLParser):
    """Collects what the tests look at: attributes, images, tables with their ancestors,
    numeric cells with their data-* keys, ids, meta tags, style and svg text."""

    VOID = {"img", "meta", "br", "hr", "input", "link", "source", "col", "area", "base", "wbr"}

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.attrs, self.imgs, self.tables, self.ids = [], [], [], [], set()
        self.metas, self.cells, self.styles, self.svgs = [], [], [], []
        self.rows = {}  # table id -> list of rows (list of (attrs, text))
        self._cell = None
        self._row = None
        self._row_attrs = {}
        self._in_style = False
        self._svg_depth = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.attrs += [(tag, k, v or "") for k, v in attrs]
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "img":
            self.imgs.append(a)
        if tag == "meta":
            self.metas.append(a)
        if tag == "table":
            self.tables.append([dict(x[1]) for x in self.stack])
            self.rows.setdefault(a.get("id", f"table{len(self.tables)}"), [])
        if tag == "tr":
            self._row = []
            self._row_attrs = a
        if tag == "thead":
            self._head_metrics = []
        if tag == "th" and getattr(self, "_head_metrics", None) is not None:
            self._head_metrics.append(a.get("data-metric"))
        if tag == "tbody" and getattr(self, "_head_metrics", None) is not None:
            self._body_metrics, self._head_metrics = self._head_metrics, None
        if tag == "td" and "data-metric" not in a and "data-case" in self._row_attrs:
            # a per-case metric table keys its rows (case, a, b) and its columns (metric)
            col = len(self._row or [])
            metrics = getattr(self, "_body_metrics", [])
            if col < len(metrics) and metrics[col]:
                a = {**{k: v for k, v in self._row_attrs.items() if k.startswith("data-")},
                     "data-metric": metrics[col]}
        if tag in ("td", "th"):
            self._cell = (a, [])
        if tag == "style":
            self._in_style = True
        if tag == "svg":
            self._svg_depth += 1
        if tag not in self.VOID:
            self.stack.append((tag, attrs))

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            a, parts = self._cell
            text = "".join(parts).strip()
            if "data-metric" in a and tag == "td":
                self.cells.append((a, text))
            if self._row is not None:
                self._row.append((a, text))
            self._cell = None
        if tag == "tr" and self._row is not None:
            table = next((dict(t[1]).get("id") for t in reversed(self.stack) if t[0] == "table"),
                         None)
            if table is not None:
                self.rows.setdefault(table, []).append(self._row)
            self._row = None
        if tag == "style":
            self._in_style = False
        while self.stack:
            t, _ = self.stack.pop()
            if t == tag:
                break

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1].append(data)
        if self._in_style:
            self.styles.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    return page


def _metrics(results: Path) -> list[dict]:
    with (results / "metrics.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _cases(results: Path) -> list[dict]:
    with (results / "cases.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _matches(printed: str, stored: str) -> bool:
    """Does the printed cell show the stored CSV value (empty CSV value: NaN -> "n/a")?"""
    if stored == "":
        return printed == "n/a"
    return math.isclose(float(printed), float(stored), rel_tol=PRINTED_REL, abs_tol=0.0)


# -- self-contained ------------------------------------------------------------------------
def test_no_network_reference_in_any_attribute_or_style(built):
    _, path = built
    page = _parse(path)
    bad = [(t, k, v[:80]) for t, k, v in page.attrs if re.search(r"https?://", v, re.I)]
    assert not bad, f"network references in attributes: {bad}"
    css = "".join(page.styles)
    assert "@import" not in css and "url(" not in css, "the style sheet loads something"
    tags = {t for t, _, _ in page.attrs}
    assert "link" not in tags and "iframe" not in tags
    # the player's few lines of script and its data are inline: no script has a source
    assert not [v for t, k, v in page.attrs if t == "script" and k == "src"]
    text = path.read_text(encoding="utf-8")
    assert "fetch(" not in text and "XMLHttpRequest" not in text and "import(" not in text


def test_every_image_is_an_embedded_png_or_inline_svg(built):
    from PIL import Image
    _, path = built
    page = _parse(path)
    assert len(page.imgs) >= 10, f"only {len(page.imgs)} images"
    for img in page.imgs:
        src = img.get("src", "")
        assert src.startswith("data:image/png;base64,"), src[:60]
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == PNG_SIGNATURE
        Image.open(io.BytesIO(data)).verify()  # a complete, decodable PNG
        assert img.get("alt"), "image without alt text"
    text = path.read_text(encoding="utf-8")
    for svg in re.findall(r"<svg\b.*?</svg>", text, flags=re.S):
        import xml.etree.ElementTree as ET
        ET.fromstring(svg)  # inline SVG, if any, must parse


def test_report_is_small_enough_to_commit(built):
    _, path = built
    assert path.stat().st_size < 3_000_000, f"{path.stat().st_size} bytes for 3 cases"


# -- content -------------------------------------------------------------------------------
def test_every_case_has_a_section_and_a_summary_row(built):
    results, path = built
    page = _parse(path)
    names = [c["case"] for c in _cases(results)]
    assert names == ["small_f050", "large_g0_v", "flutter_f120"]
    for name in names:
        assert f"case-{name}" in page.ids, f"no section for case {name}"
    summary = page.rows["summary-table"]
    first_cells = [row[0][1] for row in summary[1:]]  # header row first
    assert first_cells == names


def test_every_shown_number_equals_the_stored_metric(built):
    results, path = built
    page = _parse(path)
    stored = {(r["case"], r["a"], r["b"], r["metric"]): r["value"] for r in _metrics(results)}
    shown = {}
    for attrs, text in page.cells:
        key = (attrs["data-case"], attrs["data-a"], attrs["data-b"], attrs["data-metric"])
        assert key in stored, f"{key} is shown but not in metrics.csv"
        assert _matches(text, stored[key]), f"{key}: shown {text!r}, stored {stored[key]!r}"
        shown.setdefault(key, text)
    missing = set(stored) - set(shown)
    assert not missing, f"stored metrics not shown: {sorted(missing)[:5]}"


def test_summary_table_has_each_engine_and_model_error_and_the_best_engine_error(built):
    results, path = built
    page = _parse(path)
    metrics = _metrics(results)
    header = [t for _, t in page.rows["summary-table"][0]]
    for sim in ("pybullet", "exudyn-tree", "paper", "consistent", "linear"):
        assert f"{sim} vs exact" in header, header
    bar_col = header.index("best engine error")
    for row in page.rows["summary-table"][1:]:
        case = row[0][1]
        engine_errs = [r["value"] for r in metrics if r["case"] == case and r["metric"] == "max_err"
                       and r["b"] == "exact" and r["a"] in ("pybullet", "exudyn-tree", "exudyn")
                       and r["value"] != ""]
        printed = row[bar_col][1]
        if engine_errs:
            assert _matches(printed, min(engine_errs, key=float)), (case, printed, engine_errs)
        else:
            assert printed == "n/a", (case, printed)
        for attrs, text in row:
            if "data-metric" in attrs:
                assert attrs["data-metric"] == "max_err" and attrs["data-b"] == "exact"


def test_failed_check_is_named_in_the_headline_and_the_table(built):
    results, path = built
    page = _parse(path)
    text = path.read_text(encoding="utf-8")
    assert "checks failed" in text and "large_g0_v: max_err consistent vs exact" in text
    rows = {row[0][1]: row for row in page.rows["summary-table"][1:]}
    assert rows["large_g0_v"][-1][1].startswith("FAIL")
    assert rows["small_f050"][-1][1].startswith("pass")


def test_summary_md_lists_every_case_with_the_stored_numbers(built):
    results, path = built
    md = (path.parent / "summary.md").read_text(encoding="utf-8")
    # the summary table: the table of the "Summary of all cases" section (the headline's own
    # tables of orders, validity and engine errors come before it)
    section = md[md.index("## Summary of all cases"):].split("\n## ")[0]
    lines = [ln for ln in section.splitlines() if ln.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    stored = {(r["case"], r["a"], r["metric"]): r["value"] for r in _metrics(results)
              if r["b"] == "exact"}
    seen = []
    for ln in lines[1:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        seen.append(cells[0])
        for col, cell in zip(header, cells):
            if col.endswith(" vs exact"):
                key = (cells[0], col[: -len(" vs exact")], "max_err")
                if key in stored:
                    assert _matches(cell, stored[key]), (key, cell, stored[key])
                else:
                    assert cell == report.NOT_RUN, (key, cell)
    assert seen == [c["case"] for c in _cases(results)]


def test_sections_from_the_studies_and_provenance_are_present(built):
    results, path = built
    text = path.read_text(encoding="utf-8")
    for needle in ("Truncation study", "error budget", "backbone curves", "Work-precision",
                   "Convergence", "Linear stability", "coalesce", "The model", "Provenance",
                   "exudyn-tree", "pybullet"):
        assert needle in text, needle
    import json
    run = json.loads((results / "run.json").read_text())
    assert run["suite"]["sha256"] in text  # suite hash shown in the provenance
    for name, version in run["versions"].items():
        if version:
            assert version in text, name


def test_errata_section_renders_reference_errata(built):
    _, path = built
    text = path.read_text(encoding="utf-8")
    section = text[text.index('id="errata"'):text.index('id="provenance"')]
    if not errata_section.ERRATA_PATH.is_file():
        assert "ERRATA.md is missing" in section
        return
    for line in errata_section.ERRATA_PATH.read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            title = report.inline_html(line[3:].strip())
            assert title in section, f"errata heading {line!r} not rendered"


# -- layout: phone and desktop width, print ---------------------------------------------------
def test_viewport_meta_wrappers_and_print_styles(built):
    _, path = built
    page = _parse(path)
    assert any(m.get("name") == "viewport" and "width=device-width" in m.get("content", "")
               for m in page.metas)
    assert page.tables, "no tables"
    for ancestors in page.tables:
        assert any("overflow-x:auto" in (a.get("style") or "").replace(" ", "")
                   for a in ancestors), "a table outside an overflow-x:auto wrapper"
    css = "".join(page.styles).replace(" ", "")
    assert "img{max-width:100%" in css
    assert "@mediaprint" in css


# -- missing parts and bad input -----------------------------------------------------------
@pytest.fixture(scope="module")
def one_case(tmp_path_factory, run_suite_in):
    """Results of a one-case suite without the studies (and so without their JSON files)."""
    text = TINY_SUITE.split("[[case]]")[0] + "[[case]]" + TINY_SUITE.split("[[case]]")[3]
    return run_suite_in(tmp_path_factory.mktemp("one"), text.split("[[checks]]")[0])


def test_markdown_subset_renders_tables_in_wrappers_and_drops_link_targets():
    md = ("# T\n\nSome `code` and **bold** and a [link](https://example.org/x).\n\n"
          "| a | b |\n|---|---|\n| 1 | 2 |\n\n- one\n- two\n")
    out = report.markdown_to_html(md)
    assert "<h3>T</h3>" in out
    assert "<code>code</code>" in out and "<strong>bold</strong>" in out
    assert "example.org" not in out and "link" in out
    assert '<div class="scroll" style="overflow-x:auto"><table' in out
    assert "<li>one</li><li>two</li>" in out


def test_bad_results_dir_and_out_are_refused(tmp_path, capsys):
    with pytest.raises(ParameterError) as info:
        report.build_report(tmp_path / "nothing")
    assert info.value.field == "results_dir"
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "results_dir" in capsys.readouterr().err
    assert not (tmp_path / "nothing").exists()


def test_cli_report_of_results_without_studies_or_errata(one_case, tmp_path, monkeypatch,
                                                          capsys):
    """``crossval report DIR --out FILE``: written where asked, summary.md beside it; the
    parts the results lack (checks, the errata file) are said to be missing, and the studies
    the suite never asked for get no section and are not called missing."""
    monkeypatch.setattr(errata_section, "ERRATA_PATH", tmp_path / "no_such_ERRATA.md")
    out = tmp_path / "cli" / "report.html"
    assert main(["report", str(one_case), "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    assert (out.parent / "summary.md").is_file()
    text = out.read_text(encoding="utf-8")
    for needle in ("ERRATA.md is missing", "No checks are declared", "case-flutter_f120"):
        assert needle in text, needle
    for needle in ("truncation.json", "workprecision.json", "Missing from the results",
                   'id="truncation"', 'id="engines"'):
        assert needle not in text, needle
    assert main(["report", str(one_case), "--out", str(tmp_path / "r.txt")]) == 2
    assert not (tmp_path / "r.txt").exists()


def test_contents_and_body_come_from_one_section_list(built):
    """The contents link every section of ``SECTIONS`` and the body has exactly those
    sections, in that order: the two cannot drift apart."""
    from crossval.report.sections import SECTIONS
    from crossval.results import load_results
    results, path = built
    shown = [s for s in SECTIONS if s.shown(load_results(results))]
    assert [s.id for s in shown if s.id == "damped"] == []  # no damped case in this suite
    text = path.read_text(encoding="utf-8")
    nav = text[text.index("<nav>"):text.index("</nav>")]
    assert re.findall(r'href="#([\w-]+)"', nav) == [s.id for s in shown]
    assert re.findall(r'<section id="([\w-]+)"><h2>', text) == [s.id for s in shown]
    for s in shown:
        assert f'<section id="{s.id}"><h2>{s.title}</h2>' in text, s.id


def test_first_screen_answers_with_the_stored_numbers(built):
    """The summary says in plain sentences what is wrong with Eq. (41), how big, up to which
    amplitude it holds and how trustworthy each engine is; each number in a sentence is the
    stored one to two digits (``answer.sig``), and the table below gives it to four (``fmt``)."""
    from crossval import plots
    from crossval.report.sections import answer
    from crossval.results import load_results
    results, path = built
    res = load_results(results)
    md = (path.parent / "summary.md").read_text(encoding="utf-8")
    head = md[md.index("## In short"):md.index("## Summary of all cases")]
    (v,) = [v for v in res.truncation.variants if v.gravity]
    paper = v.amplitude_sweep.models["paper"]
    assert "**What is wrong with Eq. (41).**" in head
    assert f"grows like a^{paper.fitted_order:.2f}" in head
    assert f"Eq. (41) is {answer.sig(v.error_budget.paper_max_err)} rad off" in head
    found = [r for r in v.validity.results if r.amplitude is not None]
    for r in found:
        assert f"up to a = {answer.sig(r.amplitude)} rad" in head
    assert "**How far each engine can be trusted.**" in head
    for engine in ("pybullet", "exudyn-tree"):
        worst = max((x["value"] for x in res.metrics if x["a"] == engine and x["b"] == "exact"
                     and x["metric"] == "max_err"
                     and next(c["status"] for c in res.cases if c["case"] == x["case"]) == "ok"),
                    default=None)
        assert f"{plots.label(engine)} {answer.sig(worst)} rad" in head, engine
        assert f"| {plots.label(engine)}: worst error vs exact below flutter | {report.fmt(worst)} rad" \
            in head, engine
    # names explain themselves: no case id in the sentences
    sentences = head.split("\n\n")[0]
    for c in res.cases:
        assert c["case"] not in sentences.replace("large_g0_v: max_err", ""), c["case"]


def test_details_are_closed_and_long_tables_collapsed(built):
    _, path = built
    text = path.read_text(encoding="utf-8")
    assert "<details" in text and "<details open" not in text
    assert text.count("<details") == text.count("<summary>")
    # a table of more than COLLAPSE_ROWS rows is never outside a details block
    from crossval.report.markup import COLLAPSE_ROWS, count_rows
    depth = 0
    for m in re.finditer(r"<details\b|</details>|<table\b.*?</table>", text, flags=re.S):
        tok = m.group(0)
        if tok.startswith("<details"):
            depth += 1
        elif tok == "</details>":
            depth -= 1
        elif depth == 0:
            assert count_rows(tok) <= COLLAPSE_ROWS + 1, tok[:120]


def test_fresh_report_reads_well_in_a_real_browser(built_by_cli, chromium):
    """The report of the small suite, as Chromium renders it (see test_report_browser.py for
    the committed reports), through ``crossval report RESULTS --browser`` (the run that wrote
    the report every test here reads): no console error, images loaded, no sideways scroll,
    the player advances, the summary on the first screen (exit 0, one line per width saying
    "no problems"); screenshots beside the report."""
    from crossval.report import browser
    results, path, argv, code, out = built_by_cli
    assert argv == ["report", str(results), "--browser"] and path.parent == results
    assert code == 0, out
    for width, _ in browser.VIEWPORTS:
        assert f"report.html at {width} px: " in out and out.count("no problems") == 2, out
        assert (results / f"first-screen-{width}.png").is_file()


def test_animate_writes_a_gif_of_a_stored_case_and_refuses_what_it_cannot(built, tmp_path, capsys,
                                                                          monkeypatch):
    """``crossval animate``: one GIF frame per FRAME_DT of the stored case (0.5 s -> 13
    frames); a case that is not stored, and an .mp4 without ffmpeg, are refused with one line
    and exit 2, leaving no file."""
    from PIL import Image

    from crossval import animate
    from crossval.report import player
    results, _ = built
    gif = tmp_path / "small.gif"
    assert main(["animate", str(results), "small_f050", "--out", str(gif)]) == 0
    assert f"{gif.stat().st_size} bytes" in capsys.readouterr().out
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == round(0.5 / player.FRAME_DT) + 1
    assert main(["animate", str(results), "no_such_case", "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert "case" in err and "small_f050" in err and len(err.strip().splitlines()) == 1
    monkeypatch.setattr("matplotlib.animation.writers.is_available", lambda name: False)
    assert main(["animate", str(results), "small_f050", "--out", str(tmp_path / "m.mp4")]) == 2
    err = capsys.readouterr().err.strip()
    assert "needs ffmpeg" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "m.mp4").exists() and not (tmp_path / "x.gif").exists()
    assert animate.WRITERS[".gif"] == "pillow"
