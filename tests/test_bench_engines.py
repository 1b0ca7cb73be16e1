"""``crossval bench engines`` and ``crossval bench peers``: what they print, not how fast
anything is (speed targets are printed by the benchmark as MET / NOT MET, never asserted)."""

from __future__ import annotations

import pytest


def test_peers_row_is_one_line_when_not_installed(monkeypatch):
    from crossval.bench import peers
    monkeypatch.setattr(peers, "available", lambda: "ModuleNotFoundError: No module named 'diffrax'")
    res = peers.bench_peers(quick=True)
    text = peers.format_peers(res)
    assert not res["available"] and len(text.splitlines()) == 1 and "skipped" in text and "diffrax" in text


@pytest.mark.slow
def test_bench_engines_gives_every_engine_a_glue_factor():
    """Every available engine gets an adapter cost, a native cost and their ratio; MuJoCo and
    Exudyn carry a verdict against the target. A ratio below ~0.5 would mean the 'native'
    path does more work than the adapter -- not the same workload."""
    from crossval.bench.engines import TARGETED, bench_engines, format_engines
    res = bench_engines(quick=True, repeat=1)
    rows = {k: r for k, r in res["engines"].items() if r["available"]}
    assert {"mujoco", "exudyn", "pybullet", "pinocchio"} <= set(rows)
    for name, r in rows.items():
        if r["native_s_per_step"] is None:
            continue
        assert r["glue_factor"] > 0.5, (name, r)
        assert (r["met"] is not None) == (name in TARGETED)
    assert "glue" in format_engines(res)


def _stand_in_row(name, cls, params, state0, repeat):
    """A row of the layout ``crossval.bench.engines._row`` returns, without timing anything
    (the numbers are placeholders: this checks the file's layout, not a speed)."""
    return {"available": True, "integrator": "x", "setting": "dt 0.001", "steps": 10,
            "status": "ok", "rounds": 1, "adapter_s_per_step": 2e-6, "native_s_per_step": 1e-6,
            "glue_factor": 2.0, "targeted": name == "mujoco", "met": True if name == "mujoco"
            else None, "native": "stand-in"}


def test_bench_out_writes_a_results_file_with_provenance_and_ratios(tmp_path, monkeypatch,
                                                                    capsys):
    """``crossval bench engines --out FILE``: one JSON document, written atomically (no
    temporary file left), with the command, the commit and the versions; the claims are
    ratios (the glue factors), the absolute figures sit apart under measurements; no
    absolute machine path anywhere in it."""
    import json

    import crossval.bench.engines as be
    from crossval.cli import main
    from crossval.paths import TEMP_PREFIX
    monkeypatch.setattr(be, "_row", _stand_in_row)
    out = tmp_path / "bench.json"
    assert main(["bench", "engines", "--quick", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr()
    assert "glue" in printed.out and f"written to {out}" in printed.err
    doc = json.loads(out.read_text())
    assert (doc["kind"], doc["schema"], doc["section"]) == ("crossval bench", 1, "engines")
    prov = doc["provenance"]
    assert prov["command"] == "crossval bench engines --quick"
    assert prov["versions"]["numpy"] and prov["cpu_count"] and len(prov["load_average_start"]) == 3
    assert doc["ratios"]["mujoco"]["glue_factor"] == 2.0
    assert doc["targets"] == {"mujoco": {"glue_factor": 2.0, "met": True}}
    measured = doc["measurements"]["engines"]     # (an optional engine not installed: said)
    assert {k for k, r in measured.items() if r["available"]} == set(doc["ratios"])
    assert "ratios" in doc["note"] and "4x" in doc["note"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TEMP_PREFIX)]
    assert str(tmp_path) not in out.read_text() and '"/' not in out.read_text()


def test_bench_all_results_file_records_the_suite_path_relative(tmp_path, monkeypatch):
    """The suite split reads a run.json: its path is recorded relative to the project (or as
    a file name), never as the absolute path given; each section's stand-in result is there."""
    import crossval.bench.run as bench_run
    from crossval.bench.results import document
    for name in ("_analytic", "_profile", "_scaling", "_memory", "_dask", "_engines"):
        monkeypatch.setattr(bench_run, name, lambda *a, **k: {"available": False, "reason": "x"})
    monkeypatch.setattr(bench_run, "suite_timing", lambda path: {"available": True,
                        "path": str(path), "harness_share": 0.05, "target_share": 0.1,
                        "met": True})
    res = bench_run.run_benchmark(quick=True, run_json=tmp_path / "run.json")
    doc = document("all", res, "crossval bench all --quick")
    assert doc["measurements"]["suite"]["path"] == "run.json"
    assert doc["ratios"] == {"suite_harness_share": 0.05}
    assert doc["targets"]["suite_harness"]["met"] is True


def test_bench_maps_prints_ratios_and_writes_them(tmp_path, monkeypatch, capsys):
    """``crossval bench maps --quick --out FILE``: the sizes of the quick run, each size's time
    per cell against the smallest map's, the cache ratio against its target; the map runs
    replaced by stand-ins of their layout (the real ones take minutes; placeholders, not
    speeds)."""
    import json

    import crossval.postflutter.bench as pb
    from crossval.cli import main
    seen = {}

    def timings(sizes, model, plane, t_end):
        seen["sizes"], seen["t_end"] = sizes, t_end
        rows = [{"n": n, "cells": n * n, "wall_s": 1.0, "compute_s": 1.0, "per_cell_ms": 2.0,
                 "per_cell_ratio": 1.0, "load_average_before": 1.0, "load_average_after": 1.0}
                for n in sizes]
        return {"model": model, "plane": plane, "t_end": t_end, "workers": 2, "rows": rows,
                "target_100_s": pb.TARGET_100_S}
    monkeypatch.setattr(pb, "map_timings", timings)
    monkeypatch.setattr(pb, "cache_timing", lambda **k: {"cells": 100, "t_end": k["t_end"],
                        "first_s": 3.0, "cached_s": 0.1, "ratio": 30.0, "n_cached": 100})
    out = tmp_path / "maps.json"
    assert main(["bench", "maps", "--quick", "--out", str(out)]) == 0
    assert seen == {"sizes": pb.SIZES_QUICK, "t_end": pb.T_END_QUICK}
    text = capsys.readouterr().out
    assert "x1.00 of the smallest" in text and "target >= 20x: met" in text
    doc = json.loads(out.read_text())
    assert doc["section"] == "maps" and doc["provenance"]["command"] == "crossval bench maps --quick"
    assert doc["ratios"] == {"per_cell_over_smallest_map": {"100": 1.0, "625": 1.0},
                             "first_run_over_cached_rerun": 30.0}
    assert doc["targets"]["cached_rerun"]["met"] is True
