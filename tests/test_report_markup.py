"""The report's presentation helpers: collapsible tables, settings and counts in words,
MathML formulas, the motion player's data (cheap unit tests, no suite run)."""

import json
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from crossval.report import markup, mathml, player


def _table(n: int) -> str:
    rows = "".join(f"<tr><td>{i}</td></tr>" for i in range(n))
    return f"<table><thead><tr><th>case</th><th>x</th></tr></thead><tbody>{rows}</tbody></table>"


def test_a_table_is_collapsed_from_one_row_over_the_limit_on():
    n = markup.COLLAPSE_ROWS
    short, long_ = markup.tidy_tables(_table(n)), markup.tidy_tables(_table(n + 1))
    assert "<details" not in short and 'class="scroll"' in short
    assert long_.startswith('<details class="table"><summary>Table of case, x')
    assert f"({n + 1} rows)" in long_
    # already in a scroll box: not wrapped twice; inside a closed block: not collapsed again
    boxed = markup.scroll(_table(n + 1))
    assert markup.tidy_tables(boxed).count('class="scroll"') == 1
    inside = markup.details("s", _table(n + 1))
    assert markup.tidy_tables(inside).count("<details") == 1


def test_settings_and_counts_are_words_not_json():
    assert markup.settings_text({"fine": {"dt": 1e-3}, "coarse": {"dt": 2e-3}}) == "dt 0.001 s / 0.002 s"
    assert markup.settings_text({"fine": {"rtol": 1e-8}, "coarse": {"rtol": 1e-6}}) == "rtol 1e-08 / 1e-06"
    text = markup.counts_text({"a -> b": 1, "c -> d": 72}, "cells")
    assert text == "72 cells c → d, 1 cells a → b"
    for t in (text, markup.settings_text({"fine": {"dt": 1e-3}})):
        assert not re.search(r"[{}\"]", t), t


@pytest.mark.parametrize("code, needle", [
    ("L*g*m*(3*q1**2 + q2**2)/2", "<msup>"),
    ("-L*g*m*q1**3/2", "<mfrac>"),
    ("3*L**2*m*q1'' + L**2*m*q2'**2*(q1 - q2)", "¨"),
    ("(L*sin(q1), -L*cos(q1))", "sin"),
    ("[[2*k, 0], [0, k]]", "<mtable class=\"bmat\">"),
])
def test_formulas_of_the_errata_become_mathml(code, needle):
    ml = mathml.formula(code)
    assert ml is not None and ml.startswith("<math>") and needle in ml, (code, ml)
    ET.fromstring(ml.replace("&InvisibleTimes;", "&#8290;"))  # well-formed


@pytest.mark.parametrize("code", ["python -m reference.derivation --write-errata",
                                  "reference/derivation.py", "compare_with_paper()", "paper",
                                  "consistent", "four_terms(eom)[\"remainder\"]"])
def test_code_that_is_not_a_formula_stays_code(code):
    assert mathml.formula(code) is None
    assert markup.inline_html(f"`{code}`", math=True).startswith("<code>")


def test_player_data_is_decimated_and_rounded():
    t = np.linspace(0.0, 10.0, 1001)                    # the suite's 0.01 s samples
    q = np.column_stack([0.3 * np.cos(4 * t), 0.2 * np.sin(4 * t)])
    frames = player.frame_times(0.0, 10.0)
    assert np.allclose(np.diff(frames), player.FRAME_DT) and len(frames) == 251
    mc = player.MotionCase("subcritical", "title", "note", frames,
                           {"exact": player.resample(t, q, frames)})
    d = mc.as_dict()
    q1 = np.array(d["sims"][0]["q"][0]) * player.ANGLE_RES
    # linear interpolation of 0.01 s samples of a 4 rad/s swing: error <= (0.01*4)^2/8 * 0.3
    assert np.max(np.abs(q1 - 0.3 * np.cos(4 * frames))) <= 0.3 * (0.04 ** 2) / 8 + player.ANGLE_RES
    html = player.render([mc])
    data = re.search(r'<script type="application/json" id="player-data">(.*?)</script>', html).group(1)
    assert json.loads(data)["cases"][0]["n"] == 251
    assert len(data) < 8_000, len(data)  # two angles x 251 frames as integers
    assert 'class="pl-play"' in html and 'class="pl-slider"' in html
