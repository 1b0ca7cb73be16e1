"""The report's HTML made from source files alone (typeset equations, errata) is cached on
disk (``crossval.report.html_cache``): made once, read after that -- and never read when it
could be stale or when a test has planted something in a module it is made from.

Theory: the key is a hash of the source files (and data) the HTML is made from, so a key
that differs means other sources and the HTML is made again; the stored HTML is read only
with its own sha256, so a file edited or cut short is made again; a module holding a
function that is not its own makes every call bypass the cache. Counted by how often
``make`` runs, never by a time. (That the cached equations equal a fresh typesetting is
tested in tests/test_derivation.py, where the derivation is already paid for.)"""

from __future__ import annotations

import json
import os
import sys

import pytest

from crossval.report import html_cache

#: a module of the project that is imported here, small and SymPy-free
MODULES = ("crossval.report.style",)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv(html_cache.ENV, str(folder))
    return folder


def _counting(text: str = "<p>made</p>"):
    calls = []

    def make():
        calls.append(1)
        return text
    return make, calls


def test_made_once_then_read(cache):
    make, calls = _counting()
    assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    assert len(calls) == 1
    (stored,) = cache.glob("t-*.json")
    assert json.loads(stored.read_text())["html"] == "<p>made</p>"


def test_other_data_or_name_is_another_key(cache):
    make, calls = _counting()
    html_cache.cached("t", MODULES, make, data=b"one")
    html_cache.cached("t", MODULES, make, data=b"two")
    html_cache.cached("u", MODULES, make, data=b"one")
    assert len(calls) == 3
    assert html_cache.key_of("t", MODULES, b"one") != html_cache.key_of("t", MODULES, b"two")


def test_the_key_follows_the_source_text(cache, tmp_path, monkeypatch):
    """A module edited on disk gives a new key (read from its file, also when imported)."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "cache_probe_mod.py").write_text("def f():\n    return 1\n")
    monkeypatch.syspath_prepend(str(src))
    before = html_cache.key_of("t", ("cache_probe_mod",))
    (src / "cache_probe_mod.py").write_text("def f():\n    return 2\n")
    assert html_cache.key_of("t", ("cache_probe_mod",)) != before


def test_an_edited_or_cut_file_is_made_again(cache):
    make, calls = _counting()
    html_cache.cached("t", MODULES, make)
    (stored,) = cache.glob("t-*.json")
    text = json.loads(stored.read_text())
    stored.write_text(json.dumps({**text, "html": "<p>edited</p>"}))
    assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    stored.write_text(stored.read_text()[:20])
    assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    assert len(calls) == 3
    assert json.loads(stored.read_text())["html"] == "<p>made</p>"    # rewritten whole


def test_a_planted_function_bypasses_the_cache(cache, monkeypatch):
    """A function of a keyed module replaced (as a test plants an error) is neither read
    from the cache nor leaves anything in it; a partial counts as planted too."""
    import functools

    from crossval.report import style
    make, calls = _counting()
    html_cache.cached("t", MODULES, make)
    monkeypatch.setattr(style, "probe", lambda: 0, raising=False)
    assert not html_cache.usable(MODULES)
    html_cache.cached("t", MODULES, make)
    html_cache.cached("t2", MODULES, make)
    monkeypatch.setattr(style, "probe", functools.partial(print), raising=False)
    assert not html_cache.usable(MODULES)
    monkeypatch.undo()
    assert html_cache.usable(MODULES)
    assert len(calls) == 3 and not list(cache.glob("t2-*.json"))


def test_the_report_modules_are_their_own():
    """The modules the report's cached HTML is made from hold only their own functions (or
    ones imported under their names), so the cache is used for them."""
    from crossval.report.sections import errata, model
    for name in model.EQUATION_MODULES + errata.ERRATA_MODULES:
        __import__(name)
    assert html_cache.usable(model.EQUATION_MODULES + errata.ERRATA_MODULES)


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="root writes into a read-only folder")
def test_a_folder_that_cannot_be_written_is_no_error(tmp_path, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    monkeypatch.setenv(html_cache.ENV, str(folder / "cache"))
    make, calls = _counting()
    try:
        assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
        assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    finally:
        folder.chmod(0o700)
    assert len(calls) == 2


def test_a_cache_path_that_is_a_file_is_no_error(tmp_path, monkeypatch):
    """The cache folder's name taken by a file: made every time, no error."""
    (tmp_path / "cache").write_text("not a folder")
    monkeypatch.setenv(html_cache.ENV, str(tmp_path / "cache"))
    make, calls = _counting()
    assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    assert html_cache.cached("t", MODULES, make) == "<p>made</p>"
    assert len(calls) == 2
