"""The damped column's golden figures (tests/golden/damped_golden.json): each with its
tolerance and reason; the fast ones in the default set, the limit-cycle and Hopf ones under slow."""

from __future__ import annotations

from pathlib import Path

import pytest

from crossval import damping_study as S
from crossval import golden_groups as gg

GOLDEN_DIR = Path(__file__).parent / "golden"


def _golden():
    return gg.read_group(gg.GROUPS["damped"], GOLDEN_DIR)


def _check(fresh, golden):
    """The one rule (crossval.golden_groups.compare) on the figures recomputed here."""
    rows = gg.compare("damped", {k: g for k, g in golden.items() if k in fresh},
                      {k: f["value"] for k, f in fresh.items()})
    moved = [r.message for r in rows if not r.passed]
    assert not moved, "\n".join(moved)


def test_every_golden_figure_has_tolerance_and_reason():
    for key, g in _golden().items():
        assert g.rel > 0 and g.reason.strip(), key


def test_fast_damped_golden_figures():
    golden = _golden()
    fresh = S.golden_figures(slow=False)
    assert set(fresh) == {k for k, g in golden.items() if not g.slow}
    _check(fresh, golden)


def test_golden_comparison_bites(monkeypatch):
    """A damper on the absolute rate at B instead of the relative one (the classic convention
    slip) moves the decay and paradox figures far outside their tolerances."""
    from reference.models import base
    orig = base.TwoBarColumnModel.residual

    def absolute_rate_damper(self, y):
        r1, r2 = orig(self, y)
        # undo -w_c2 (q2' - q1') on both rows, apply -w_c2 q2' on row 2 only
        d2 = self.w_c2 * (y[3] - y[2])
        return r1 - d2, r2 + d2 - self.w_c2 * y[3]

    from reference import batch
    monkeypatch.setattr(base.TwoBarColumnModel, "residual", absolute_rate_damper)
    monkeypatch.setattr(batch, "numba_available", lambda: False)  # numpy path: uses residual
    golden = _golden()
    fresh = {k: v for k, v in S.golden_figures(slow=False).items() if k.startswith("decay/")}
    with pytest.raises(AssertionError, match="decay/exact/mode1"):
        _check(fresh, golden)


@pytest.mark.slow
def test_slow_damped_golden_figures():
    golden = _golden()
    fresh = S.golden_figures(slow=True)
    assert set(fresh) == set(golden)
    _check(fresh, golden)
