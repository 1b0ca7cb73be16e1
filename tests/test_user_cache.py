"""The machine's cache folders (reference/user_cache.py): one place names them, one variable
moves them all or turns them off, a kind's own variable moves that kind alone; and with
caching off, each cache makes what it is asked for without reading or writing a file."""

from __future__ import annotations

import pytest
import sympy as sp

from reference import user_cache as uc

KINDS = tuple(uc.KIND_ENV)


@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    for var in (uc.ENV, "XDG_CACHE_HOME", *uc.KIND_ENV.values()):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    return monkeypatch


def test_default_xdg_root_and_kind_variables(clean_env, tmp_path):
    for kind in KINDS:
        assert uc.user_cache_dir(kind) == tmp_path / "home" / ".cache" / "crossval" / kind
    clean_env.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert uc.user_cache_dir("sympy") == tmp_path / "xdg" / "crossval" / "sympy"
    clean_env.setenv(uc.ENV, str(tmp_path / "all"))
    assert [uc.user_cache_dir(k) for k in KINDS] == [tmp_path / "all" / k for k in KINDS]
    clean_env.setenv(uc.KIND_ENV["report"], str(tmp_path / "rep"))
    assert uc.user_cache_dir("report") == tmp_path / "rep"
    assert uc.user_cache_dir("kernels") == tmp_path / "all" / "kernels"
    with pytest.raises(ValueError, match="unknown cache kind 'nope'"):
        uc.user_cache_dir("nope")


def test_every_cache_module_asks_user_cache(clean_env, tmp_path):
    from crossval.report import html_cache
    from reference import kernel_cache, symbolic_cache
    clean_env.setenv(uc.ENV, str(tmp_path / "all"))
    assert kernel_cache.cache_dir() == tmp_path / "all" / "kernels"
    assert symbolic_cache.cache_folder() == tmp_path / "all" / "sympy"
    assert html_cache.cache_dir() == tmp_path / "all" / "report"
    assert (kernel_cache.ENV, symbolic_cache.ENV, html_cache.ENV) == (
        uc.KIND_ENV["kernels"], uc.KIND_ENV["sympy"], uc.KIND_ENV["report"])


def test_caching_off_reads_and_writes_nothing(clean_env, tmp_path):
    from crossval.report import html_cache
    from reference import symbolic_cache
    clean_env.setenv(uc.ENV, "off")
    assert uc.caching_off()
    calls = []
    x = sp.Symbol("x")
    for _ in range(2):
        got = symbolic_cache.cached_expressions("t", (uc,), lambda: calls.append(1) or {"e": x + 1})
        assert got == {"e": x + 1}
        assert html_cache.cached("t", ("reference.user_cache",),
                                 lambda: calls.append(1) or "<p>x</p>") == "<p>x</p>"
    assert len(calls) == 4, "a cache answered although caching is off"
    assert not html_cache.usable(("reference.user_cache",))
    assert not (tmp_path / "home").exists() and not (tmp_path / "off").exists()


def test_a_planted_function_is_seen(monkeypatch):
    """``own_functions`` sees a stand-in put into a module (the test every cache makes
    before it reads) and accepts the module as it is."""
    from reference import derivation
    assert uc.own_functions((derivation, "reference.derivation", "not.imported"))
    monkeypatch.setattr(derivation, "kinematics", lambda vertical=1: None)
    assert not uc.own_functions((derivation,))
    assert not uc.own_functions(("reference.derivation",))


def test_caching_off_gives_the_in_process_kernel(clean_env, tmp_path):
    """With caching off no kernel file is written or looked for: ``kernel_for`` says why
    (its callers then compile the kernel in the process, as for a folder that cannot be
    written) and ``is_cached`` is False."""
    from reference import kernel_cache
    from reference.models.paper import PaperModel
    clean_env.setenv(uc.ENV, "off")
    kernel, why = kernel_cache.kernel_for(PaperModel)
    assert kernel is None and "caching is off" in why, why
    assert not kernel_cache.is_cached(PaperModel)
    assert not (tmp_path / "home").exists()
