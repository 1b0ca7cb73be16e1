"""One golden schema and one comparison rule over every group (``crossval.golden_groups``).

The recomputation of each group's figures is tested by the group's own regression tests
(test_golden, test_damped_golden, test_chain_report, test_postflutter_golden); here: every
golden file reads in the common schema, the rule passes a figure within its tolerance and
fails one outside, a check that compares nothing is an error, and the CLI maps these to its
exit codes. Compute functions are replaced by the stored values (plus a chosen shift): the
rule, not the physics, is under test.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from crossval import golden_groups as gg
from crossval.golden_file import GoldenFileError

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"


def test_the_default_golden_folder_is_the_tests_one():
    """Library and CLI default: the project's tests/golden, whatever the current directory."""
    assert gg.GOLDEN_DIR.resolve() == GOLDEN_DIR


@pytest.mark.parametrize("name", list(gg.GROUPS))
def test_every_group_file_reads_in_the_common_schema(name):
    figures = gg.read_group(gg.GROUPS[name], GOLDEN_DIR)
    assert figures, name
    for fid, g in figures.items():
        assert g.reason.strip() and g.rel >= 0 and g.abs >= 0, (name, fid)
        assert g.value is None or isinstance(g.value, (int, float)), (name, fid)


def _stored(name, shift=None):
    """The compute function returning the file's own values (one figure shifted by ``shift``
    times its allowed difference)."""
    figures = gg.read_group(gg.GROUPS[name], GOLDEN_DIR)

    def compute(slow):
        out = {k: g.value for k, g in figures.items() if slow or not g.slow}
        if shift is not None:
            k = next(k for k, g in figures.items() if g.value and (slow or not g.slow))
            g = figures[k]
            out[k] = g.value + shift * (g.abs + g.rel * abs(g.value))
        return out
    return compute


@pytest.mark.parametrize("shift, passed", [(None, True), (0.5, True), (2.0, False)])
def test_one_rule_passes_within_and_fails_outside_the_tolerance(monkeypatch, shift, passed):
    monkeypatch.setitem(gg.GROUPS, "chain", _with(gg.GROUPS["chain"],
                                                  compute=_stored("chain", shift)))
    rows = gg.check(["chain"], GOLDEN_DIR)
    golden = gg.read_group(gg.GROUPS["chain"], GOLDEN_DIR)
    assert {r.id for r in rows} == {k for k, g in golden.items() if not g.slow}  # fast only
    assert all(r.passed for r in rows) is passed
    if not passed:
        assert sum(not r.passed for r in rows) == 1


def _with(group, **kw):
    from dataclasses import replace
    return replace(group, **kw)


def test_a_figure_not_recomputed_fails_and_a_new_one_is_named(monkeypatch):
    base = _stored("damped")

    def compute(slow):
        out = base(slow)
        out.pop(next(iter(out)))
        out["decay/new/figure"] = 1.0
        return out
    monkeypatch.setitem(gg.GROUPS, "damped", _with(gg.GROUPS["damped"], compute=compute))
    bad = [r for r in gg.check(["damped"], GOLDEN_DIR) if not r.passed]
    assert len(bad) == 2
    assert any("was not recomputed" in r.message for r in bad)
    assert any("not in the golden file" in r.message for r in bad)


def _write_chain_file(folder, fields):
    from crossval.golden_file import write_golden
    write_golden(gg.group_document(gg.GROUPS["chain"], fields), folder / "chain_golden.json")


def test_a_check_that_compares_nothing_is_an_error(tmp_path, monkeypatch):
    _write_chain_file(tmp_path, {"x": {"value": 1.0, "rel": 1e-6, "abs": 0.0,
                                       "reason": "a slow one", "slow": True}})
    monkeypatch.setitem(gg.GROUPS, "chain", _with(gg.GROUPS["chain"],
                                                  compute=lambda slow: {"x": 1.0}))
    with pytest.raises(GoldenFileError, match="no golden figure compared"):
        gg.check(["chain"], tmp_path)
    assert all(r.passed for r in gg.check(["chain"], tmp_path, slow=True))
    with pytest.raises(GoldenFileError, match="unknown golden group 'nope'"):
        gg.check(["nope"], tmp_path)
    with pytest.raises(GoldenFileError, match="damped_golden.json: no golden file"):
        gg.check(["damped"], tmp_path)


def test_cli_golden_groups_exit_codes(monkeypatch, capsys):
    from crossval.cli import main
    monkeypatch.setitem(gg.GROUPS, "chain", _with(gg.GROUPS["chain"],
                                                  compute=_stored("chain")))
    assert main(["golden", "chain", "--golden-dir", str(GOLDEN_DIR)]) == 0
    assert "chain:" in capsys.readouterr().out
    monkeypatch.setitem(gg.GROUPS, "chain", _with(gg.GROUPS["chain"],
                                                  compute=_stored("chain", 3.0)))
    assert main(["golden", "chain", "--golden-dir", str(GOLDEN_DIR)]) == 1
    assert "MOVED" in capsys.readouterr().out
    assert main(["golden", "nope", "--golden-dir", str(GOLDEN_DIR)]) == 2
    assert "unknown golden group" in capsys.readouterr().err


def test_update_writes_the_group_file_at_the_given_path(tmp_path, monkeypatch):
    import json

    from crossval import chain_golden
    fig = {"a": {"value": 2.0, "rel": 1e-9, "abs": 0.0, "reason": "closed form", "slow": False,
                 "kind": "exact"}}
    monkeypatch.setattr(chain_golden, "golden_figures", lambda slow=False: fig)
    paths = gg.update(["chain"], tmp_path)
    assert paths == [tmp_path / "chain_golden.json"]
    doc = json.loads(paths[0].read_text())
    assert doc["group"] == "chain" and doc["schema"] == 2
    assert doc["provenance"]["command"] == "crossval golden chain --update"
    # the group's own keys beyond the schema's go to the figure's details
    assert doc["figures"] == [{"figure": "a", "value": 2.0, "rel": 1e-9, "abs": 0.0,
                               "reason": "closed form", "slow": False,
                               "details": {"kind": "exact"}}]
    assert gg.read_group(gg.GROUPS["chain"], tmp_path)["a"].value == 2.0
