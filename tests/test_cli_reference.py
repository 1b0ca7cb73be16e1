"""``crossval simulate`` / ``crossval stability`` (crossval/cli.py): bad input and the good path."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from crossval.cli import EXIT_BAD_INPUT, EXIT_OK, main

GOOD = ["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "0.5", "--dt", "0.05"]


def _replace(args, flag, value):
    args = list(args)
    if flag in args:
        args[args.index(flag) + 1] = value
    else:
        args += [flag, value]
    return args


#: (id, argv without --out, text the one-line message must contain: the field)
BAD_SIMULATE = [
    ("unknown-key", GOOD + ["--param", "mass=2"], "mass"),
    ("no-equals", GOOD + ["--param", "m2"], "KEY=VALUE"),
    ("non-numeric", GOOD + ["--param", "k=stiff"], "k="),
    ("negative-mass", GOOD + ["--param", "m=-1"], "m = -1"),
    ("zero-length", GOOD + ["--param", "L=0"], "L = 0"),
    ("nan-stiffness", GOOD + ["--param", "k=nan"], "k = nan"),
    ("negative-force", GOOD + ["--param", "F=-5"], "F = -5"),
    ("q0-one-number", _replace(GOOD, "--q0", "0.1"), "--q0"),
    ("q0-three-numbers", _replace(GOOD, "--q0", "0.1,0.1,0.1"), "--q0"),
    ("q0-text", _replace(GOOD, "--q0", "up,down"), "--q0"),
    ("q0-out-of-range", _replace(GOOD, "--q0", "4,0"), "q1 = 4"),
    ("qdot0-malformed", GOOD + ["--qdot0", "1;2"], "--qdot0"),
    ("unknown-engine", _replace(GOOD, "--engine", "ansys"), "engine"),
    ("zero-t-end", _replace(GOOD, "--t-end", "0"), "t_end"),
    ("negative-t-end", _replace(GOOD, "--t-end", "-1"), "t_end"),
    ("text-t-end", _replace(GOOD, "--t-end", "long"), "--t-end"),
    ("zero-dt", _replace(GOOD, "--dt", "0"), "dt"),
    ("negative-dt", _replace(GOOD, "--dt", "-0.1"), "dt"),
    ("dt-above-t-end", _replace(GOOD, "--dt", "1.0"), "dt"),
    ("rtol-too-large", GOOD + ["--rtol", "0.5"], "rtol"),
    ("missing-q0", [a for a in GOOD if a not in ("--q0", "0.1,0.1")], "--q0"),
]


def _assert_one_line_error(capsys, rc, must_contain):
    out, err = capsys.readouterr()
    assert rc == EXIT_BAD_INPUT, f"exit code {rc}, stderr {err!r}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line, got {err!r}"
    assert lines[0].startswith("crossval: error:"), lines[0]
    assert must_contain in lines[0], f"message does not name {must_contain!r}: {lines[0]}"
    assert "Traceback" not in err and "Traceback" not in out
    assert out == "", f"nothing may be printed to stdout on bad input: {out!r}"


@pytest.mark.parametrize("argv,field", [c[1:] for c in BAD_SIMULATE], ids=[c[0] for c in BAD_SIMULATE])
def test_simulate_bad_input(tmp_path, capsys, argv, field):
    out = tmp_path / "run.csv"
    rc = main(argv + ["--out", str(out)])
    _assert_one_line_error(capsys, rc, field)
    assert not out.exists(), "the --out file must not be written on bad input"
    assert list(tmp_path.iterdir()) == [], "no temp file may be left behind"


BAD_STABILITY = [
    ("unknown-key", ["stability", "--json", "--param", "E=1"], "E"),
    ("non-numeric", ["stability", "--json", "--param", "g=earth"], "g="),
    ("out-of-range", ["stability", "--json", "--param", "k=-3"], "k = -3"),
    ("unknown-option", ["stability", "--jsn"], "--jsn"),
]


@pytest.mark.parametrize("argv,field", [c[1:] for c in BAD_STABILITY], ids=[c[0] for c in BAD_STABILITY])
def test_stability_bad_input(capsys, argv, field):
    _assert_one_line_error(capsys, main(argv), field)


def test_unknown_subcommand(capsys):
    _assert_one_line_error(capsys, main(["simulat"]), "simulat")


# -- good path --------------------------------------------------------------------------------
def test_simulate_writes_csv_on_every_dt(tmp_path, capsys):
    out = tmp_path / "run.csv"
    rc = main(GOOD + ["--param", "F=100", "--out", str(out)])
    assert rc == EXIT_OK, capsys.readouterr().err
    lines = out.read_text().splitlines()
    assert lines[0] == "t,q1,q2,q1dot,q2dot"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (11, 5)
    # the grid is k dt computed in floats: 1e-12 s covers the rounding of k * 0.05
    np.testing.assert_allclose(data[:, 0], 0.05 * np.arange(11), rtol=0, atol=1e-12)
    np.testing.assert_allclose(data[0, 1:], [0.1, 0.1, 0.0, 0.0], rtol=0, atol=0)
    assert np.all(np.isfinite(data))


def test_simulate_to_stdout_matches_library(capsys):
    """``crossval simulate`` prints what the library call it stands for returns, bit for
    bit: ``crossval.simulators.simulate`` (the Python API of docs/python-api.md), the route
    a suite's case takes too."""
    from crossval.simulators import simulate
    from models.column import ColumnParams, ColumnState
    from models.settings import RunSettings

    assert main(GOOD) == EXIT_OK
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "t,q1,q2,q1dot,q2dot"
    data = np.array([[float(x) for x in ln.split(",")] for ln in out[1:]])
    ref = simulate("exact", ColumnParams(), ColumnState(q=(0.1, 0.1)),
                   RunSettings(t_end=0.5, dt=0.05))
    # the CSV prints %.17g: the round trip through text is exact
    np.testing.assert_array_equal(data[:, 1:], ref.y)


def test_stability_json(capsys):
    assert main(["stability", "--json", "--param", "g=0"]) == EXIT_OK
    rep = json.loads(capsys.readouterr().out)
    for key in ("flutter_load", "divergence_load", "frequencies"):
        assert key in rep, key
    # Ziegler: flutter_load is root-polished to ~4 eps
    assert rep["flutter_load"] == pytest.approx((3.5 - 2**0.5) * 100.0, rel=1e-9)
    # divergence regime beyond the second coalescence, (7/2 + sqrt 2) k/L at g = 0 (Ziegler)
    assert rep["divergence_load"] == pytest.approx((3.5 + 2**0.5) * 100.0, rel=1e-9)
    assert rep["static_buckling_load"] is None
    assert len(rep["frequencies"]) == 2


def test_stability_text(capsys):
    from models.column import DEFAULT_COLUMN
    from reference.stability import divergence_load, flutter_load

    assert main(["stability"]) == EXIT_OK
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"flutter load    : {flutter_load(DEFAULT_COLUMN):.10g} N"
    assert out[1] == f"divergence load : {divergence_load(DEFAULT_COLUMN):.10g} N"


def test_console_script_smoke(tmp_path):
    exe = shutil.which("crossval")
    cmd = [exe] if exe else [sys.executable, "-m", "crossval.cli"]
    out = tmp_path / "run.csv"
    ok = subprocess.run(cmd + GOOD + ["--out", str(out)], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert out.read_text().splitlines()[0] == "t,q1,q2,q1dot,q2dot"
    bad = subprocess.run(cmd + _replace(GOOD, "--q0", "0.1") + ["--out", str(tmp_path / "bad.csv")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.csv").exists()
