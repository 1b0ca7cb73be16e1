"""The study registry: a study is one module + one registry line, run by ``crossval run``,
stored sealed in the suite's results folder and read back typed; its table is validated.
"""

from __future__ import annotations

import json
import sys
import types
from dataclasses import dataclass

import pytest

from crossval.records import Record
from crossval.studies import registry
from crossval.suite import SuiteError, load_suite

BASE = """\
name = "st"
[defaults]
simulators = ["exact", "paper"]
t_end = 0.2
dt_out = 0.01
[[case]]
name = "small"
params = { load_ratio = 0.5 }
q0 = [0.05, 0.05]
"""


@pytest.fixture
def toy_study(monkeypatch):
    """A study registered the way a contributor adds one: a module (here built in memory)
    with a config dataclass, a typed result and ``run``; and one line in the registry."""
    mod = types.ModuleType("toy_study_module")

    @dataclass(frozen=True)
    class ToyConfig:
        scale: float = 1.0

        def __post_init__(self):
            from models.column import ParameterError
            if not (0 < self.scale <= 10):
                raise ParameterError("scale", self.scale, "must be in (0, 10]")

    class ToyResult(Record):
        flutter_times_scale: float
        calls: int

    def run(params, config):
        from reference.stability import flutter_load
        return ToyResult(flutter_times_scale=config.scale * flutter_load(params), calls=1)

    mod.ToyConfig, mod.ToyResult, mod.run = ToyConfig, ToyResult, run
    monkeypatch.setitem(sys.modules, "toy_study_module", mod)
    monkeypatch.setitem(registry.REGISTRY, "toy", registry.StudyType(
        "toy", "toy_study_module", config="ToyConfig", result="ToyResult"))
    return mod


def test_a_registered_study_runs_is_stored_sealed_and_read_back_typed(tmp_path, toy_study,
                                                                      run_suite_in):
    from crossval.results import load_results
    from crossval.validate import check_results_dir
    from reference.stability import flutter_load
    out = run_suite_in(tmp_path, BASE + "[toy]\nscale = 2.0\n")
    res = load_results(out)
    assert res.requested == ["toy"] and res.missing == []
    toy = res.studies["toy"]
    assert isinstance(toy, toy_study.ToyResult)
    # theory: twice the flutter load of the default column (closed form, to round-off)
    assert toy.flutter_times_scale == pytest.approx(2 * flutter_load(res_params()), rel=1e-12)
    run = json.loads((out / "run.json").read_text())
    assert run["studies"]["toy"]["status"] == "ok" and "toy.json" in run["files"]
    seal = json.loads((out / "cache" / "studies" / "toy.json").read_text())
    from crossval.integrity import sha256_file
    assert seal["arrays_sha256"] == sha256_file(out / "toy.json") == run["files"]["toy.json"]
    # a changed result file is refused on read, naming the file
    (out / "toy.json").write_text(json.dumps({"flutter_times_scale": 1.0, "calls": 1}))
    with pytest.raises(ValueError, match="toy.json"):
        check_results_dir(out)


def res_params():
    from models.column import DEFAULT_COLUMN
    return DEFAULT_COLUMN


@pytest.mark.parametrize("table, field", [("[toy]\nscal = 2.0\n", "scal"),
                                          ("[toy]\nscale = 20.0\n", "scale")])
def test_a_study_table_with_a_bad_key_is_refused_naming_file_table_key(tmp_path, toy_study,
                                                                       table, field):
    path = tmp_path / "s.toml"
    path.write_text(BASE + table)
    with pytest.raises(SuiteError) as exc:
        load_suite(path)
    assert exc.value.file == str(path) and exc.value.case == "[toy]" and exc.value.field == field


def test_an_unregistered_study_table_is_an_unknown_key(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE + "[hopfx]\na = 1\n")
    with pytest.raises(SuiteError, match="hopfx"):
        load_suite(path)


@pytest.mark.parametrize("table, field", [
    ("[chain]\nchain_nss = [2]\n", "chain_nss"),
    ("[chain]\nchain_ns = [2, 3]\n", "chain_ns"),          # lacks the Richardson sequence
    ("[chain]\ncost_engines = [\"nope\"]\n", "cost_engines"),
    ("[chain]\ncost_t_end = 0\n", "cost_t_end"),
    ("[chain]\ncost_repeats = 0\n", "cost_repeats"),
    ("[chain]\ncost_engines = [\"mujoco\"]\ncost_ns = [2, 4]\n", "cost_ns")])
def test_chain_table_is_validated(tmp_path, table, field):
    path = tmp_path / "s.toml"
    path.write_text(BASE + table)
    with pytest.raises(SuiteError) as exc:
        load_suite(path)
    assert exc.value.case == "[chain]" and exc.value.field == field


def test_every_registered_study_declares_run_config_and_result():
    """The registry's metadata is what the modules hold (read from the objects)."""
    for name, st in registry.REGISTRY.items():
        assert callable(st.run_function()), name
        assert st.result_class() is not None and hasattr(st.result_class(), "from_dict"), name
        if st.config is not None:
            assert st.config_class() is not None, name
        assert st.result_file == f"{name}.json"
