"""The project's files speak of the project alone: no absolute paths of the machines that
wrote them, and no references to the tracker's issue numbers or to how the work was
organised, in any tracked text file (code, docstrings, suites, docs, committed results and
their provenance). Each finding names the file and the line."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: absolute machine paths: a root folder of a build or home directory followed by a name
#: (``/tmp/x``, ``/work/...``, ``/home/user``); URLs and ``/proc`` test inputs are not paths
#: of a machine that wrote the file
ABSOLUTE_PATH = re.compile(r"(?<![\w.:/~-])/(?:work|tmp|home|root|Users|mnt|scratch)/[\w.+-]+")
#: references to the issue tracker or to the organisation of the work
ISSUE_REF = re.compile("|".join([
    r"\bissues?[ -]?#?\d+\b",            # "issue 3", "issue-3", "issue #12"
    r"\bstop ?\d+\b",                    # "stop 10"
    r"\bthe " + "lead\\b",               # written split so this file passes its own test
]), flags=re.I)

#: inputs of the hostile-input corpus and of path checks: absolute paths on purpose
PATH_INPUTS = {
    "tests/test_hostile.py": "test inputs: absolute paths a user might give",
    "tests/test_cli.py": "test inputs",
    "tests/test_hygiene.py": "this file's own patterns",
}
#: generated results written before their text was cleaned: (file, what it still says).
#: Each entry must still be true (the test fails once the file is regenerated, so that the
#: entry is removed here); they go with the next run of the command named.
STALE_GENERATED: dict[tuple[str, str], str] = {}
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".json", ".csv", ".html", ".cfg", ".ini",
                 ".yml", ".yaml", ".sh", ".rst", ""}


def _tracked() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: no list of tracked files")
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    return [f for f in out.splitlines() if Path(f).suffix in TEXT_SUFFIXES
            and (ROOT / f).is_file()]


def _text(rel: str) -> str:
    try:
        return (ROOT / rel).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return ""


#: substrings without which a pattern cannot match (lower case): a text holding none of them
#: is not scanned by the regular expression (a plain substring search is many times faster)
NEEDS = {ABSOLUTE_PATH: tuple(f"/{d}/" for d in ("work", "tmp", "home", "root", "users",
                                                 "mnt", "scratch")),
         ISSUE_REF: ("issue", "stop", "lead")}


def _matches(text: str, pattern: re.Pattern):
    """(line number, match, line) of every match of ``pattern`` in ``text``: the pattern runs
    over the whole text at once (no pattern spans a line break, and a line's start is
    preceded by a newline, which no lookbehind here excludes), the line is found only for
    a match."""
    for m in pattern.finditer(text):
        start = text.rfind("\n", 0, m.start()) + 1
        end = text.find("\n", m.end())
        yield text.count("\n", 0, m.start()) + 1, m, text[start:end if end >= 0 else None]


def _scan(text: str, pattern: re.Pattern):
    """``_matches``, skipped when the text holds none of the pattern's ``NEEDS``."""
    low = text.lower()
    if any(w in low for w in NEEDS[pattern]):
        yield from _matches(text, pattern)


def test_no_absolute_machine_paths():
    hits = []
    for rel in _tracked():
        if rel in PATH_INPUTS:
            continue
        for no, m, _ in _scan(_text(rel), ABSOLUTE_PATH):
            hits.append(f"{rel}:{no}: {m.group(0)}")
    assert not hits, ("absolute machine paths in tracked files (store paths relative to the "
                      "results folder or the repository):\n" + "\n".join(hits[:50]))


def test_no_issue_numbers_or_session_words():
    stale = {f for f, _ in STALE_GENERATED}
    hits = []
    for rel in _tracked():
        if rel in stale or rel == "tests/test_hygiene.py":
            continue
        for no, m, line in _scan(_text(rel), ISSUE_REF):
            hits.append(f"{rel}:{no}: {m.group(0)!r} in {line.strip()[:100]!r}")
    assert not hits, ("the project's text speaks of the project: say what the code does, "
                      "not which issue or session it came from:\n" + "\n".join(hits[:50]))


def test_stale_generated_entries_are_still_stale():
    tracked = set(_tracked())
    gone = [f"{f} ({what}): regenerated -- remove its STALE_GENERATED entry"
            for (f, what) in STALE_GENERATED
            if f not in tracked or what not in (ROOT / f).read_text(encoding="utf-8")]
    assert not gone, "\n".join(gone)


def test_patterns_bite():
    """The patterns find what they are for, and leave ordinary text alone."""
    for text in ("/work/wt/x/crossval/suites/a.toml", "at /tmp/damping_src/x", "/home/ann/x"):
        assert ABSOLUTE_PATH.search(text), text
    for text in ("https://example.org/work/x", "reports/default/run.json", "~/tmp/x", "a/b"):
        assert not ABSOLUTE_PATH.search(text), text
    for text in ("the canonical case of issue 3", "(issue #12)", "the issue-3 floor",
                 "closing note of stop 10", "committed by the " + "lead"):
        assert ISSUE_REF.search(text), text
    for text in ("an issue with the step", "stop the run", "the leading constant"):
        assert not ISSUE_REF.search(text), text


def test_matches_name_the_line_of_each_hit():
    """The whole-text scan reports what a line-by-line scan would: every hit with its line's
    number and text, a hit at a line's very start included."""
    text = "first line\n/tmp/a at the start\nmid /home/b and /work/c\nlast"
    found = [(no, m.group(0), line) for no, m, line in _matches(text, ABSOLUTE_PATH)]
    assert found == [(2, "/tmp/a", "/tmp/a at the start"),
                     (3, "/home/b", "mid /home/b and /work/c"),
                     (3, "/work/c", "mid /home/b and /work/c")]
    per_line = [(no, m.group(0)) for no, line in enumerate(text.splitlines(), 1)
                for m in ABSOLUTE_PATH.finditer(line)]
    assert [(no, hit) for no, hit, _ in found] == per_line
    # the substring prefilter lets every one of the patterns' own examples through
    for pattern, texts in ((ABSOLUTE_PATH, ("/work/wt/x", "at /tmp/d/x", "/home/ann/x",
                                            "/Users/a", "/mnt/b", "/root/c", "/scratch/d")),
                           (ISSUE_REF, ("of issue 3", "(Issue #12)", "the issue-3 floor",
                                        "of STOP 10", "by the " + "Lead"))):
        for t in texts:
            assert list(_scan(t, pattern)), (pattern.pattern, t)
