"""Engines as plug-ins: the example package under examples/example_plugin/ is
installed into a temporary directory (``pip install --no-deps --no-build-isolation --target``,
never into the global site-packages) and then run, in a fresh process whose PYTHONPATH holds
that directory, through ``crossval simulate``, a suite with a work-precision study, and the
report -- the whole path a user's own engine takes. The registry side (discovery, a name
clash, a target that is not an Engine) is tested in-process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import models.engines as registry
from models.column import ColumnState
from models.engines.ladder import Q0, canonical_params
from models.settings import RunSettings

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_SRC = ROOT / "examples" / "example_plugin"
NAME = "example-plugin"


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory):
    """The example plug-in installed into its own target directory (wheel built with the
    setuptools already installed here: no download, no change to site-packages)."""
    site = tmp_path_factory.mktemp("plugin") / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                           "--no-index", "--quiet", "--target", str(site), str(PLUGIN_SRC)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return site


#: what the registry and the plots make of the installed plug-in (run in its process)
PROBE = """
import json
from models.engines import ENGINES, BUILTIN_ENGINES, NOT_INSTALLED, get_engine
c = get_engine('example-plugin')
from crossval.plots import label
print(json.dumps([list(ENGINES), list(BUILTIN_ENGINES), c.__module__, c.distribution,
                  label(c.name), list(NOT_INSTALLED)]))
"""


PLUGIN_SUITE = """
name = "plugin"
description = "the example plug-in beside a built-in engine"
[defaults]
simulators = ["exact", "paper", "example-plugin", "mujoco"]
t_end = 1.0
dt_out = 0.01
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }
[defaults.settings.exact]
rtol = 1e-12
atol = 1e-14
[[case]]
name = "a010_f050"
params = { load_ratio = 0.5 }
q0 = [0.1, 0.1]
# the plug-in's RK4 at dt = 1e-3 over 1 s: ~2e-10 rad, relative ~1e-9
[[checks]]
metric = "rel_max_err"
a = "example-plugin"
b = "exact"
max = 1e-7
# the same RK4 on the same equations as MuJoCo's: the two agree to round-off (~1e-15)
[[checks]]
metric = "max_err"
a = "mujoco"
b = "example-plugin"
max = 1e-12
[workprecision]
t_end = 0.5
engines = ["example-plugin", "mujoco"]
engine_dts = { example-plugin = [1e-2, 5e-3, 2.5e-3], mujoco = [1e-2, 5e-3, 2.5e-3] }
dop853_rtols = [1e-6, 1e-8]
radau_rtols = [1e-4]
rk4_dts = [0.01]
"""


@pytest.fixture(scope="module")
def plugin_runs(plugin_site, tmp_path_factory, one_process):
    """The probe, ``crossval simulate --engine example-plugin`` and ``crossval run`` of
    PLUGIN_SUITE with ``--report``, in ONE process whose PYTHONPATH holds the plug-in's target
    directory (conftest's ``run_in_one_process``: the process start and the imports are paid
    once). -> (its folder, {"probe" | "simulate" | "run": result})."""
    tmp = tmp_path_factory.mktemp("plugin-runs")
    (tmp / "plugin.toml").write_text(PLUGIN_SUITE)
    P = canonical_params()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin_site), str(ROOT)]),
           "MPLBACKEND": "Agg"}
    commands = {
        "probe": ("python", PROBE, tmp),
        "simulate": ("crossval", ["simulate", "--engine", NAME, "--param", f"F={P.F!r}", "--q0",
                                  "0.1,0.1", "--t-end", "1", "--out", str(tmp / "run.csv")], tmp),
        "run": ("crossval", ["run", str(tmp / "plugin.toml"), "--out", str(tmp / "out"),
                             "--jobs", "1", "--report"], tmp),
    }
    return tmp, dict(zip(commands, one_process(list(commands.values()), env=env)))


def test_installed_plugin_is_discovered_and_simulates(plugin_runs, exact_dense):
    """Through the entry point only: the registry lists it after the built-ins, the plots
    take its label from its class, and ``crossval
    simulate --engine example-plugin`` writes a CSV whose angles match ``exact`` to RK4's
    error at dt = 1e-3 over 1 s (~2e-10 rad; 1e-8 as its declared floor)."""
    tmp, done = plugin_runs
    probe = done["probe"]
    assert probe.returncode == 0, probe.stderr
    names, builtins, module, dist, plot_label, missing = json.loads(probe.stdout)
    builtins = [b for b in builtins if b not in missing]  # an optional one not installed
    assert plot_label == "example plug-in (point-mass chain, RK4)"  # its class data, in the plots
    assert names == builtins + [NAME] and module == "crossval_example_plugin"
    assert dist == "crossval-example-plugin"
    sim = done["simulate"]
    assert sim.returncode == 0, sim.stderr
    data = np.loadtxt(tmp / "run.csv", delimiter=",", skiprows=1)
    ref = exact_dense(canonical_params(), Q0, t_end=1.0)(data[:, 0])[:2].T
    assert len(data) == 1001 and np.max(np.abs(data[:, 1:3] - ref)) <= 1e-8


def test_installed_plugin_runs_in_a_suite_study_and_report(plugin_runs):
    """A suite naming the plug-in runs it, checks it (both checks pass: its own error bar and
    round-off agreement with MuJoCo's RK4, the same scheme on the same mechanics), its
    work-precision series is fitted at order 4 (+-0.3) and the report names it."""
    tmp, done = plugin_runs
    res = done["run"]
    assert res.returncode == 0, res.stdout + res.stderr
    wp = json.loads((tmp / "out" / "workprecision.json").read_text())
    series = {s["name"]: s for s in wp["series"]}
    assert series[NAME]["available"] and abs(series[NAME]["fitted_order"] - 4) <= 0.3, series[NAME]
    assert NAME in (tmp / "out" / "report.html").read_text()


# -- the plug-in engine itself (from its source, in-process) -------------------------------
@pytest.fixture
def plugin_module(monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGIN_SRC))
    import crossval_example_plugin
    return crossval_example_plugin


def test_plugin_engine_measured_order(plugin_module, exact_dense):
    """Its own RK4: prediction order 4 (read from the engine object); measured on 2 s of the
    canonical case at dt = 1e-2, 5e-3, 2.5e-3 (errors 1e-6..1e-9 rad, far above the
    reference's ~1e-12): fitted slope within +-0.3 of it."""
    engine = plugin_module.PointMassChainEngine()
    P, ref = canonical_params(), exact_dense(canonical_params(), Q0, t_end=2.0)
    dts, errs = (1e-2, 5e-3, 2.5e-3), []
    for dt in dts:
        tr = engine.simulate(P, ColumnState(q=Q0), RunSettings(t_end=2.0, dt=dt))
        assert tr.ok, tr.message
        errs.append(float(np.max(np.abs(tr.q - ref(tr.t)[:2].T))))
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(order - engine.order) <= 0.3, (order, errs)


def test_plugin_equations_from_bodies_equal_exact(plugin_module):
    """Its Jacobian-assembled derivative equals the exact model's (dampers included) to
    round-off: the plug-in is a real, independent build, not a copy of an analytic model."""
    from reference.models import ExactModel
    P = canonical_params().with_(c1=0.3, c2=0.2)
    chain, exact = plugin_module.PointMassChain(P), ExactModel(P)
    for y in np.random.default_rng(5).uniform(-2, 2, size=(30, 4)):
        want = exact.rhs(0.0, y)
        assert np.max(np.abs(chain.rhs(y) - want)) <= 1e-11 * max(1.0, np.max(np.abs(want)))


# -- the registry side -------------------------------------------------------------------
class _EP:
    def __init__(self, name, value):
        self.name, self.value = name, value


def test_plugin_cannot_replace_a_builtin(monkeypatch):
    monkeypatch.setattr(registry, "entry_points", lambda group: [
        _EP("mujoco", "evil:Engine"), _EP("mine", "pkg.mod:Mine")])
    with pytest.warns(UserWarning, match="built-in"):
        found = registry.discover_plugins()
    assert found == {"mine": "pkg.mod:Mine"}


def test_registry_refuses_a_target_that_is_not_an_engine_of_that_name(monkeypatch):
    monkeypatch.setitem(registry.ENGINES, "not-an-engine", "models.column:ColumnParams")
    with pytest.raises(TypeError, match="not an Engine"):
        registry.get_engine("not-an-engine")
    monkeypatch.setitem(registry.ENGINES, "wrong-name", "models.engines.mujoco_column:MujocoColumn")
    with pytest.raises(TypeError, match="declares name 'mujoco'"):
        registry.get_engine("wrong-name")
