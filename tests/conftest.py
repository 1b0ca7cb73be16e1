"""Fixtures shared by the test modules (one definition each, no copies between files).

- ``golden_file``: the golden file of the regression tests (the library takes its path as an
  argument; this is the one place the tests name it);
- ``exact_dense``: the dense ``exact`` reference, ``exact_dense(params, q0, qdot0, t_end)``
  -> DOP853 dense output ``sol(t)`` of shape (4,) or (4, len(t)), cached per argument set;
- ``write_suite``: ``write_suite(text, name="suite.toml", directory=tmp_path)`` writes a suite
  TOML file and returns its path;
- ``run_suite_in``: ``run_suite_in(directory, text)`` writes the suite and runs it
  serially (no progress bar) into ``directory / "results"``; returns that directory;
- ``tiny_map_suite``: the text of a suite with a 3 x 3 ``[map]`` study (``TINY_MAP_SUITE``);
  ``tiny_map_run``: that suite run once per session by ``crossval run`` -> (results folder,
  exit code); a test that changes the folder works on a copy;
- ``one_process``: ``one_process(commands, setup="", env=None)`` runs several ``crossval``
  commands (and Python probes) in ONE fresh interpreter, each with its own captured output
  (``run_in_one_process``).
"""

from __future__ import annotations

import functools
import sys
import textwrap
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
GOLDEN_FILE = TESTS_DIR / "golden" / "truncation_golden.json"

#: tolerances of the dense reference: rtol 1e-13 (atol 1e-15) with DOP853's order-7 dense
#: output gives an error of ~1e-12 rad over 10 s, far below any engine's or model's error
EXACT_RTOL, EXACT_ATOL = 1e-13, 1e-15


@functools.lru_cache(maxsize=None)
def dense_exact(params, q0=(0.1, 0.1), qdot0=(0.0, 0.0), t_end=10.0):
    """``exact`` at rtol 1e-13 with DOP853's dense output (order-7 interpolant): its error,
    ~1e-12 rad, is far below any engine's, so it can be evaluated on any engine's grid."""
    from scipy.integrate import solve_ivp

    from models.column import ColumnState
    from reference.models import ExactModel
    y0 = ColumnState(q=tuple(q0), qdot=tuple(qdot0)).y
    sol = solve_ivp(ExactModel(params).rhs, (0.0, t_end), y0, method="DOP853", rtol=EXACT_RTOL,
                    atol=EXACT_ATOL, dense_output=True)
    assert sol.success, sol.message
    return sol.sol


@pytest.fixture(scope="session")
def exact_dense():
    """The cached dense-reference builder (see ``dense_exact``)."""
    return dense_exact


@pytest.fixture(scope="session")
def golden_file() -> Path:
    return GOLDEN_FILE


@pytest.fixture
def write_suite(tmp_path):
    """``write_suite(text, name="suite.toml", directory=tmp_path)`` -> the file's path."""
    def write(text: str, name: str = "suite.toml", directory: Path | None = None) -> Path:
        path = Path(directory if directory is not None else tmp_path) / name
        path.write_text(text)
        return path
    return write


def run_suite_text(directory: Path, text: str) -> Path:
    """Write ``text`` as a suite into ``directory`` and run it serially; the results dir."""
    from crossval.runner import run_suite
    from crossval.suite import load_suite
    suite_file = Path(directory) / "suite.toml"
    suite_file.write_text(textwrap.dedent(text))
    out = Path(directory) / "results"
    run_suite(load_suite(suite_file), out, jobs=1, progress=False)
    return out


@pytest.fixture(scope="session")
def run_suite_in():
    """``run_suite_in(directory, text)``: see ``run_suite_text``."""
    return run_suite_text


#: a suite whose [map] study is a 3 x 3 map of 4-s cells in the load-amplitude plane (F / F_fl
#: in {0.5, 1.0, 1.5}, a0 in {0.01, 0.1, 1.0} rad): exact's map, MuJoCo's own map at its default
#: dt = 1e-2 s, and MuJoCo on 2 of exact's cells; one process, no sensitivity reruns
TINY_MAP_SUITE = """
name = "maptiny"
description = "a 3 x 3 map of 4-s cells"

[defaults]
simulators = ["exact"]
t_end = 0.5
dt_out = 0.01
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }

[[case]]
name = "cell"
description = "one cell of the map's column as a case"
params = { load_ratio = 0.8 }
q0 = [0.05, 0.05]

[map]
planes = ["load-amplitude"]
models = ["exact"]
n = 3
t_end = 4.0
engine_cells = 2
engines = ["mujoco"]
sensitivity = false
jobs = 1
mujoco = true
"""


@pytest.fixture(scope="session")
def tiny_map_suite() -> str:
    """The text of ``TINY_MAP_SUITE`` (tests edit it with ``str.replace``)."""
    return TINY_MAP_SUITE


@pytest.fixture(scope="session")
def tiny_map_run(tmp_path_factory):
    """``TINY_MAP_SUITE`` run once by ``crossval run --jobs 1``: (results folder, exit code).
    Shared by every test that reads it: one that changes the folder works on a copy."""
    from crossval.cli import main
    d = tmp_path_factory.mktemp("maptiny")
    (d / "suite.toml").write_text(TINY_MAP_SUITE)
    code = main(["run", "--quiet", str(d / "suite.toml"), "--out", str(d / "results"),
                 "--jobs", "1"])
    return d / "results", code


#: the driver of ``run_in_one_process`` (run with ``python -c``): executes SETUP, then each
#: command of the JSON list ``sys.argv[1]`` in its folder, with file descriptors 1 and 2
#: captured (output of compiled code counts too), and writes [exit code, stdout, stderr] per
#: command to ``sys.argv[2]``, SETUP's own first
_ONE_PROCESS_DRIVER = """
import json, os, sys, tempfile

def _captured(fn):
    sys.stdout.flush(); sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile() as o, tempfile.TemporaryFile() as e:
        os.dup2(o.fileno(), 1); os.dup2(e.fileno(), 2)
        try:
            code = fn()
        except SystemExit as exc:
            code = exc.code
        finally:
            sys.stdout.flush(); sys.stderr.flush()
            os.dup2(saved[0], 1); os.dup2(saved[1], 2)
        o.seek(0); e.seek(0)
        return [code, o.read().decode(), e.read().decode()]

def _python(code):
    exec(compile(code, "<probe>", "exec"), dict(globals()))
    return 0

def _setup():
    exec(compile(SETUP, "<setup>", "exec"), globals())
    return 0

done = [_captured(_setup)]
from crossval.cli import main
for kind, payload, cwd in json.loads(sys.argv[1]):
    os.chdir(cwd)
    done.append(_captured((lambda: _python(payload)) if kind == "python"
                          else (lambda: main(payload))))
with open(sys.argv[2], "w") as fh:
    json.dump(done, fh)
"""


class ProcessResult:
    """What one command printed and its exit code (``subprocess.CompletedProcess``'s names)."""

    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_in_one_process(commands, setup: str = "", env=None, timeout: float = 600):
    """``commands``: [(kind, payload, cwd)], kind ``"crossval"`` (payload: its arguments,
    run by ``crossval.cli.main``) or ``"python"`` (payload: code; its globals are SETUP's).
    One fresh interpreter (cwd the repository, environment ``env``) runs ``setup``, then
    the commands in order, each in its folder with its own captured stdout and stderr:
    a process start and the imports (most of a small command's time) are paid once.
    ``setup`` must print nothing (when each command had its own process, what it printed
    went into every command's output). Returns one ``ProcessResult`` per command."""
    import json
    import os
    import subprocess
    import tempfile
    with tempfile.TemporaryDirectory(prefix="one-process-") as tmp:
        out = Path(tmp) / "results.json"
        code = "SETUP = " + repr(textwrap.dedent(setup)) + "\n" + _ONE_PROCESS_DRIVER
        proc = subprocess.run([sys.executable, "-c", code,
                               json.dumps([[k, p, str(c)] for k, p, c in commands]), str(out)],
                              capture_output=True, text=True, cwd=TESTS_DIR.parent,
                              timeout=timeout, env=env if env is not None else dict(os.environ))
        assert proc.returncode == 0 and out.is_file(), proc.stdout + proc.stderr
        (setup_code, setup_out, setup_err), *done = json.loads(out.read_text())
    assert (setup_code, setup_out, setup_err) == (0, "", ""), (setup_out, setup_err)
    assert len(done) == len(commands)
    return [ProcessResult(*d) for d in done]


@pytest.fixture(scope="session")
def one_process():
    """``one_process(commands, setup="", env=None)``: see ``run_in_one_process``."""
    return run_in_one_process


@pytest.fixture(scope="session")
def local_cluster():
    """A real ``distributed.LocalCluster``: 2 single-thread worker processes (with nannies,
    which restart a killed worker) on 127.0.0.1, no dashboard; one per session (it takes a
    few seconds to start). Yields a connected ``Client``."""
    import logging
    distributed = pytest.importorskip("distributed")
    # silence_logs: the nanny's messages about the worker a test kills on purpose are noise
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  silence_logs=logging.CRITICAL) as cluster:
        with distributed.Client(cluster) as client:
            yield client


@pytest.fixture(scope="session")
def chromium():
    """The Chromium executable for the browser tests (``crossval.report.browser``). Absent
    outside CI: the test is skipped with the reason; in CI (``CI=true``) it must run, so a
    missing browser fails it (``.ci/run`` installs chromium and playwright)."""
    import os

    from crossval.report.browser import find_chromium
    exe = find_chromium()
    if exe is None:
        reason = ("chromium or playwright is not installed (apt-get install chromium; "
                  "pip install playwright)")
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI=true but " + reason + ": .ci/run installs them")
        pytest.skip(reason)
    return exe


#: session fixtures of this file that run a suite, shared by tests of several modules: the
#: tests that use one form one xdist group of its name (the suite runs in one worker, once)
SHARED_RUN_FIXTURES = ("tiny_map_run",)


def _module_fixture_group(item) -> str | None:
    """The test module of ``item`` if the test uses a fixture of wider than function scope
    defined in that module (e.g. a module-scoped suite run shared by its tests), the name of
    the ``SHARED_RUN_FIXTURES`` fixture it uses, else None."""
    module = item.nodeid.split("::", 1)[0]
    info = getattr(item, "_fixtureinfo", None)
    shared = [n for n in SHARED_RUN_FIXTURES if n in getattr(item, "fixturenames", ())]
    if shared:
        return shared[0]
    for defs in (info.name2fixturedefs.values() if info is not None else ()):
        for fd in defs:
            if fd.scope != "function" and fd.baseid and fd.baseid.split("::", 1)[0] == module:
                return module
    return None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Two rules for a parallel run (a pytest-xdist worker):

    - a test that uses a module-scoped (or wider) fixture of its own module gets that
      module as its ``xdist_group``: with ``--dist loadgroup`` (pyproject's addopts) all such
      tests of a module run in one worker, so the fixture is built once, not once per worker;
      every other test is scheduled on its own. (tryfirst: the mark must be there before
      pytest-xdist's own hook appends the group to the test ids.)
    - tests marked ``serial`` cannot share the machine (a cluster, ports, signals, timing):
      they are skipped, visibly, and .ci/run runs them apart afterwards with ``-m serial``."""
    import os
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    for item in items:
        group = _module_fixture_group(item)
        if group is not None and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(group))
    skip = pytest.mark.skip(reason="serial: run apart (python -m pytest -m serial)")
    for item in items:
        if item.get_closest_marker("serial") is not None:
            item.add_marker(skip)


# -- files opened (the report reads its results folder only) --------------------------------
_OPENED: list[str] | None = None


def _audit(event, args):
    if _OPENED is not None and event == "open" and isinstance(args[0], (str, bytes, Path)):
        _OPENED.append(str(Path(args[0] if not isinstance(args[0], bytes)
                                else args[0].decode()).resolve()))


@pytest.fixture(scope="session")
def opened_files():
    """``with opened_files() as opened:`` records (resolved paths) every file opened in the
    block (``sys.addaudithook`` cannot be removed: it is installed once per session and
    inert outside a block)."""
    sys.addaudithook(_audit)

    class Recorder:
        def __enter__(self):
            global _OPENED
            _OPENED = []
            return _OPENED

        def __exit__(self, *exc):
            global _OPENED
            _OPENED = None
    return Recorder
