"""``crossval postflutter``: the JSON it prints, and bad input refused before any run."""

import json

import pytest

from crossval.cli import EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_OK, main


def run_json(capsys, *argv):
    code = main(["postflutter", *argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_postflutter_json_has_status_amplitude_window_frequencies(capsys):
    code, out = run_json(capsys, "--engine", "exact", "--load-ratio", "1.05", "--q0", "0.01,0.01",
                         "--t-end", "200")
    assert code == EXIT_OK
    assert out["status"] == "ok" and out["window"] == [100.0, 200.0]
    assert set(out["amplitude"]) == {"q1", "q2"}
    # the settled amplitude at 1.05 F_fl (tests/test_postflutter_runs.py measures its
    # independence of tolerance and grid): q1 ~ 0.218 rad; a sanity range, not a regression
    assert 0.1 < out["amplitude"]["q1"] < 0.4 and out["amplitude"]["q2"] > out["amplitude"]["q1"]
    assert len(out["frequencies"]) >= 1 and 5.0 < out["frequencies"][0] < 9.0   # near omega_fl
    assert out["load_ratio"] == pytest.approx(1.05, rel=1e-12)


def test_postflutter_reports_a_blow_up_with_its_time(capsys):
    code, out = run_json(capsys, "--engine", "linear", "--load-ratio", "1.05", "--q0", "0.01,0.01",
                         "--t-end", "200", "--window", "150,200")
    assert code == EXIT_CHECK_FAILED
    assert out["status"] == "diverged" and 0 < out["t_fail"] < 200
    assert out["amplitude"] is None and out["window"] == [150.0, 200.0]


@pytest.mark.parametrize("argv, flag", [
    (["--engine", "nope"], "engine"),
    (["--engine", "exact", "--window", "150,250"], "--window"),
    (["--engine", "exact", "--window", "150"], "--window"),
    (["--engine", "exact", "--param", "F=100", "--load-ratio", "1.1"], "--load-ratio"),
    (["--engine", "exact", "--rtol", "5"], "--rtol"),
    (["--engine", "pybullet", "--t-end", "-1"], "--t-end"),
])
def test_postflutter_bad_input_names_the_flag_and_runs_nothing(capsys, argv, flag):
    base = ["--q0", "0.01,0.01"] + ([] if "--t-end" in argv else ["--t-end", "200"])
    assert main(["postflutter", *argv, *base]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert captured.out == ""                      # nothing ran, nothing printed
    assert flag in captured.err, captured.err
