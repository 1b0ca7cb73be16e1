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
