"""The on-disk cache of SymPy results (reference/symbolic_cache.py).

Theory: ``srepr`` is exact (integers, rationals, the symbols' assumptions), so an expression
read back from its ``srepr`` is the same tree (``==``) and prints the same code; a file is
used only if its body hashes to the recorded value and reads back to the same text, so a
truncated, edited or foreign file is recomputed, never used; a folder that cannot be written
gives the computed result and no file.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import sympy as sp

from reference import symbolic_cache as sc

x, y = sp.symbols("x y", positive=True)
q = sp.Symbol("q", real=True)
EXPRS = {"a": sp.Matrix([[sp.Rational(1, 3) * x * sp.sin(q - y)], [x ** 2 + sp.cos(q) / 7]]),
         "b": sp.exp(-x) * sp.Integer(10) ** 40 + sp.Float("0.1", 30) * y}
MODULES = (sys.modules[__name__],)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv(sc.ENV, str(tmp_path / "sympy"))
    return tmp_path / "sympy"


def _counting():
    calls = []

    def compute():
        calls.append(1)
        return dict(EXPRS)
    return compute, calls


def test_written_once_then_read_back_equal(folder):
    compute, calls = _counting()
    first = sc.cached_expressions("t", MODULES, compute)
    path = sc.cache_path("t", MODULES)
    assert path.parent == folder and path.is_file() and not list(folder.glob("*.tmp"))
    second = sc.cached_expressions("t", MODULES, compute)
    assert len(calls) == 1, "computed again although the file holds it"
    for k in EXPRS:
        assert second[k] == first[k] == EXPRS[k] and sp.srepr(second[k]) == sp.srepr(EXPRS[k]), k
    # symbols are equal only with the same assumptions: x positive, q real
    assert second["a"].free_symbols == {x, y, q} != {sp.Symbol("x"), y, q}


@pytest.mark.parametrize("damage", ["truncated", "edited", "rehashed-edit", "not-json", "emptied"])
def test_a_damaged_file_is_recomputed_and_rewritten(folder, damage):
    compute, calls = _counting()
    sc.cached_expressions("t", MODULES, compute)
    path = sc.cache_path("t", MODULES)
    text = path.read_text()
    doc = json.loads(text)
    if damage == "truncated":
        path.write_text(text[: len(text) // 2])
    elif damage == "edited":       # a number changed, the hash left as written
        assert "Rational(1, 3)" in doc["body"]["a"]
        doc["body"]["a"] = doc["body"]["a"].replace("Rational(1, 3)", "Rational(1, 4)")
        path.write_text(json.dumps(doc))
    elif damage == "rehashed-edit":  # hash fits, but the text is not what srepr writes
        doc["body"]["b"] = "Add(Symbol('x', positive=True),  Integer(1))"
        doc["sha256"] = sc._body_hash(doc["body"])
        path.write_text(json.dumps(doc))
    elif damage == "not-json":
        path.write_text("{not json")
    else:
        path.write_text("")
    got = sc.cached_expressions("t", MODULES, compute)
    assert len(calls) == 2, f"{damage}: the damaged file was used"
    assert all(got[k] == EXPRS[k] for k in EXPRS)
    assert json.loads(path.read_text()) == json.loads(text), f"{damage}: not rewritten"


def test_the_key_follows_the_source_and_the_name(folder):
    import reference.derivation as d
    import reference.derivation_damping as dd
    assert sc.source_key((d,)) != sc.source_key((dd,)) != sc.source_key((d, dd))
    assert sc.source_key((d, dd)) == sc.source_key((d, dd))
    assert sc.cache_path("u", MODULES) != sc.cache_path("t", MODULES)


def test_unwritable_folder_computes_without_a_file(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(sc.ENV, str(blocker / "sympy"))   # under a regular file: not creatable
    compute, calls = _counting()
    got = sc.cached_expressions("t", MODULES, compute)
    assert got["b"] == EXPRS["b"] and len(calls) == 1
    sc.cached_expressions("t", MODULES, compute)
    assert len(calls) == 2 and blocker.read_text() == ""


def test_general_equations_round_trip_to_the_same_numbers(tmp_path):
    """The general column's equations (however this process got them: the machine's cache
    folder) written and read back are the same trees, and their lambdified right-hand
    sides give the same bits."""
    from models.column import ColumnParams
    from reference import derivation_general as dg
    eqs = dg.general_equations()
    sc._write(tmp_path / "g.json", {k: sp.srepr(v) for k, v in eqs.items()})
    back = sc._read(tmp_path / "g.json")
    assert back is not None and set(back) == set(eqs)
    p = ColumnParams(mu=1.3, kappa=0.7, J=0.15, c1=0.4, c2=0.6, F=60.0)
    args = (0.1, -0.2, 0.3, 0.05, 0.0, 0.0) + dg.param_values(p)
    for k in eqs:
        assert back[k] == eqs[k], k
        syms = dg.STATE + (dg.QDD[0], dg.QDD[1]) + dg.GENERAL_PARAMS
        f_a, f_b = (sp.lambdify(syms, list(e), "numpy") for e in (eqs[k], back[k]))
        assert np.array_equal(np.array(f_a(*args), float), np.array(f_b(*args), float)), k


@pytest.mark.slow    # a fresh derivation: a few seconds of SymPy
def test_cached_general_equations_are_a_fresh_derivation():
    from reference import derivation_general as dg
    fresh, cached = dg.derive_general_equations(), dg.general_equations()
    assert set(fresh) == set(cached)
    for k in fresh:
        assert fresh[k] == cached[k], k


def test_cached_taylor_parts_are_the_derived_ones():
    """The Taylor parts the Hopf computations read (G6) are those of the model's
    equations: for "consistent" (the cheapest to derive again) checked here, for every
    model in the slow test below."""
    from reference import derivation_general as dg
    fresh = dg.taylor_parts(dg.model_equations("consistent"))
    cached = dg.model_taylor_parts("consistent")
    assert set(fresh) == set(cached) and all(fresh[k] == cached[k] for k in fresh)
    with pytest.raises(KeyError, match="unknown model"):
        dg.model_taylor_parts("no-such-model")


@pytest.mark.slow    # every model's Taylor parts derived again
@pytest.mark.parametrize("key", ["exact", "consistent", "paper"])
def test_cached_taylor_parts_are_a_fresh_derivation(key):
    from reference import derivation_general as dg
    fresh = dg.taylor_parts(dg.model_equations(key))
    cached = dg.model_taylor_parts(key)
    assert set(fresh) == set(cached) and all(fresh[k] == cached[k] for k in fresh), key
