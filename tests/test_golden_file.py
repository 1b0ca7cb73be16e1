"""The golden file layout (``crossval.golden_file``): one reader for every group, checked
before use, and the rewrite into it kept every figure.

Prediction for the rewrite: ``crossval golden --reformat`` moves bytes, not numbers, so every
figure of every group must come out with the same id, the same value, tolerance (rel, abs)
and reason, bit for bit, as in the last committed file of the older layout: the two versions
on either side of the rewrite are read from the git history (the older one with this test's
own reading of those layouts, not the converter's), so a later deliberate ``--update`` of a
group does not make this test fail.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from crossval import golden_groups as gg
from crossval.golden_file import (MAX_GOLDEN_BYTES, SCHEMA_VERSION, GoldenDoc, GoldenFigure,
                                  GoldenFileError, read_golden, write_golden)

ROOT = Path(__file__).resolve().parents[1]
GOLDEN_DIR = ROOT / "tests" / "golden"


def _git(*args) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True, timeout=60).stdout


def _at_the_rewrite(rel: str) -> tuple[dict, dict] | None:
    """(the last committed version of ``rel`` in an older layout, the version that rewrote it
    into the current schema): the commit just after the old one in the file's history, or
    the working tree when the rewrite is not committed yet. None if it never was older."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: no history of the golden files")
    commits = _git("log", "--format=%H", "--", rel).split()       # newest first
    for i, commit in enumerate(commits):
        try:
            doc = json.loads(_git("show", f"{commit}:{rel}"))
        except (subprocess.CalledProcessError, ValueError):
            continue
        if doc.get("schema") != SCHEMA_VERSION:
            rewrite = (json.loads(_git("show", f"{commits[i - 1]}:{rel}")) if i > 0
                       else json.loads((ROOT / rel).read_text()))
            return doc, rewrite
    return None


def _old_figures(doc: dict) -> dict[str, tuple]:
    """id -> (value, rel, abs, reason, slow) of a file of an older layout: figures as an
    object keyed by id (chain, damped, post-flutter) or as an array with a tolerance object
    (truncation)."""
    figs = doc["figures"]
    if isinstance(figs, dict):
        return {k: (f["value"], f["rel"], f.get("abs", 0.0), f["reason"], f.get("slow", False))
                for k, f in figs.items()}
    return {f["id"]: (f["value"], f["tolerance"]["rel"], f["tolerance"]["abs"], f["reason"],
                      False) for f in figs}


@pytest.mark.parametrize("name", list(gg.GROUPS))
def test_the_rewrite_kept_every_value_tolerance_and_reason(name):
    group = gg.GROUPS[name]
    pair = _at_the_rewrite(f"tests/golden/{group.file}")
    if pair is None:
        pytest.skip(f"{group.file} has no committed version of an older layout")
    old, rewrite = pair
    now = GoldenDoc.from_dict(rewrite).by_id()
    assert rewrite["group"] == name
    new = {k: (g.value, g.rel, g.abs, g.reason, g.slow) for k, g in now.items()}
    before = _old_figures(old)
    assert set(new) == set(before), name
    changed = [f"{k}: {before[k]} -> {new[k]}" for k in before if before[k] != new[k]]
    assert not changed, "\n".join(changed)
    assert len(new) == len(before) > 0


def test_reformat_converts_an_older_file_into_the_committed_one(tmp_path):
    """``--reformat`` of the last older truncation file gives the figures (details included)
    and sources of the version that rewrote it, and a second ``--reformat`` changes no
    figure."""
    pair = _at_the_rewrite("tests/golden/truncation_golden.json")
    if pair is None:
        pytest.skip("no committed truncation file of an older layout")
    old, rewrite = pair
    (tmp_path / "truncation_golden.json").write_text(json.dumps(old))
    gg.reformat(["truncation"], tmp_path)
    got = read_golden(tmp_path / "truncation_golden.json", "truncation")
    committed = GoldenDoc.from_dict(rewrite)
    assert got.figures == committed.figures and got.sources == committed.sources
    assert got.title == gg.GROUPS["truncation"].title
    gg.reformat(["truncation"], tmp_path)
    assert read_golden(tmp_path / "truncation_golden.json").figures == committed.figures


@pytest.mark.parametrize("name", list(gg.GROUPS))
def test_every_committed_file_is_of_the_schema_and_its_group(name):
    group = gg.GROUPS[name]
    doc = read_golden(GOLDEN_DIR / group.file, name)
    assert doc.group == name and doc.title == group.title and doc.figures
    assert GoldenDoc.from_dict(doc.as_dict()) == doc                      # round trip
    assert (GOLDEN_DIR / group.file).stat().st_size < MAX_GOLDEN_BYTES / 10


def _doc(**figure) -> GoldenDoc:
    f = {"figure": "a/b", "value": 1.5, "rel": 1e-9, "abs": 0.0, "reason": "closed form",
         "slow": False, **figure}
    return GoldenDoc("chain", "t", (GoldenFigure.from_dict(f),))


def _write_raw(path: Path, edit) -> None:
    doc = _doc().as_dict()
    edit(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("provenance"), r"lacks 'provenance'"),
    (lambda d: d.update(extra=1), r"unknown key 'extra'"),
    (lambda d: d.update(figures={}), r"'figures' must be an array"),
    (lambda d: d["figures"].append(3), r"figures\[1\]: must be an object"),
    (lambda d: d["figures"][0].update(value=None), None),                  # must stay None
    (lambda d: d["figures"][0].update(value=True), r"'value' = True: must be a number or null"),
    (lambda d: d["figures"][0].update(rel=float("inf")), r"'rel' = inf: must be a finite"),
    (lambda d: d["figures"][0].update(figure=""), r"'figure' \(the id\) is empty"),
    (lambda d: d["figures"][0].update(unit=3), r"'unit' must be a string"),
    (lambda d: d["figures"][0].update(details=[]), r"'details' must be an object"),
    (lambda d: d["provenance"].update(t=[1.0, float("nan")]), r"provenance\.t\[1\]: not a finite"),
    (lambda d: d.update(group="damped"), r"'group' = 'damped': the file of group 'chain'"),
])
def test_reader_names_the_file_and_the_field(tmp_path, edit, message):
    path = tmp_path / "g.json"
    _write_raw(path, edit)
    if message is None:
        assert read_golden(path, "chain").figures[0].value is None
        return
    with pytest.raises(GoldenFileError, match=r"^.*g\.json: .*" + message) as exc:
        read_golden(path, "chain")
    assert "\n" not in str(exc.value)


def test_size_bound_refuses_before_reading(tmp_path, monkeypatch):
    import builtins
    path = tmp_path / "big.json"
    with open(path, "wb") as fh:
        fh.truncate(MAX_GOLDEN_BYTES + 1)                 # sparse: no disk used
    opened = []
    real_open = builtins.open
    monkeypatch.setattr(builtins, "open", lambda p, *a, **k: opened.append(p) or
                        real_open(p, *a, **k))
    with pytest.raises(GoldenFileError, match=f"beyond the bound of {MAX_GOLDEN_BYTES} bytes"):
        read_golden(path)
    assert str(path) not in map(str, opened), "the oversized file was opened"


def test_not_utf8_and_not_json_are_one_line(tmp_path):
    (tmp_path / "a.json").write_bytes(b'{"schema": 2, "t": "\xff"}')
    (tmp_path / "b.json").write_text("[1, 2")
    for name in ("a.json", "b.json"):
        with pytest.raises(GoldenFileError, match=rf"{name}: unreadable golden file"):
            read_golden(tmp_path / name)


def test_writer_refuses_what_the_reader_would(tmp_path):
    path = tmp_path / "g.json"
    with pytest.raises(GoldenFileError, match=r"not written: .*'reason' is empty"):
        write_golden(_doc(reason=" "), path)
    with pytest.raises(GoldenFileError, match=r"not written: .*'rel' = -1"):
        write_golden(_doc(rel=-1.0), path)
    assert not path.exists()
    write_golden(_doc(), path)
    assert read_golden(path, "chain") == _doc()


def test_reformat_refuses_a_file_of_no_known_layout(tmp_path):
    (tmp_path / "chain_golden.json").write_text(json.dumps({"figures": 5}))
    with pytest.raises(GoldenFileError, match=r"chain_golden.json: neither of the current nor"):
        gg.reformat(["chain"], tmp_path)


def test_cli_bad_golden_file_is_exit_2_before_any_recompute(tmp_path, monkeypatch, capsys):
    from dataclasses import replace

    from crossval.cli import main

    def boom(slow):
        raise AssertionError("recomputed although a golden file is bad")
    for name in ("chain", "damped"):
        monkeypatch.setitem(gg.GROUPS, name, replace(gg.GROUPS[name], compute=boom))
    shutil.copy(GOLDEN_DIR / "chain_golden.json", tmp_path)
    _write_raw(tmp_path / "damped_golden.json", lambda d: d["figures"][0].pop("slow"))
    assert main(["golden", "chain", "damped", "--golden-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("damped_golden.json: 'group' = 'chain': the file of group 'damped' "
                        "was expected") and "\n" not in err
