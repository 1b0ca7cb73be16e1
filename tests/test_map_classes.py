"""Map cells say which instability: post-buckling apart from post-flutter, each cell's linear
region, the disagreement of two maps per class of the reference and per region, and the
linear boundaries drawn on every map."""

from __future__ import annotations

import numpy as np

from crossval.postflutter.maps import (BUCKLED, CLASS_NAMES, ESCAPED, NEAR, POST, REGIONS,
                                       MapResult, MapSpec, classify, disagreement,
                                       linear_boundaries, region)
from reference import stability


def test_post_buckling_is_a_late_window_of_one_sign():
    a0 = 0.05
    base = {"status": "ok", "t_fail": None, "amp_q2": 0.1}
    # settled about a buckled state: q1 in [0.30, 0.34] -- whatever its amplitude ratio
    assert classify({**base, "amp_q1": 0.34, "min_q1": 0.30, "max_q1": 0.34}, a0) == BUCKLED
    assert classify({**base, "amp_q1": 0.34, "min_q1": -0.34, "max_q1": -0.30}, a0) == BUCKLED
    # small oscillation about a buckled state below 3 a0: post-buckling, not "near"
    assert classify({**base, "amp_q1": 0.12, "min_q1": 0.10, "max_q1": 0.12}, a0) == BUCKLED
    # passing the upright: near / post-flutter by the amplitude rule as before
    assert classify({**base, "amp_q1": 0.14, "min_q1": -0.14, "max_q1": 0.13}, a0) == NEAR
    assert classify({**base, "amp_q1": 0.5, "min_q1": -0.5, "max_q1": 0.49}, a0) == POST
    # records without the extremes (older caches): the amplitude rule
    assert classify({**base, "amp_q1": 0.5}, a0) == POST
    assert classify({"status": "diverged", "amp_q1": None, "t_fail": 3.0}, a0) == ESCAPED


def _map(klass, regions):
    n = klass.shape[0]
    spec = MapSpec("load-gamma", "exact", n=n, t_end=10.0)
    return MapResult(spec, spec.x, spec.y, klass, np.zeros((n, n, 2)), np.zeros((n, n)),
                     np.zeros((n, n)), regions=regions)


def test_disagreement_per_reference_class_and_region():
    n = 10
    ref = np.full((n, n), NEAR)
    ref[:, 5:] = BUCKLED                      # 50 cells post-buckling in the reference
    other = ref.copy()
    other[:3, 5:] = ESCAPED                   # 15 of them swing over in the other model
    other[0, 0] = POST                        # and one near cell
    regions = np.zeros((n, n), dtype=int)
    regions[:, 5:] = REGIONS.index("divergence")
    d = disagreement(_map(other, regions), _map(ref, regions))
    assert d["cells"] == 16
    assert d["by_reference_class"][CLASS_NAMES[BUCKLED]] == {"cells": 50, "disagree": 15}
    assert d["by_reference_class"][CLASS_NAMES[NEAR]] == {"cells": 50, "disagree": 1}
    assert d["by_region"]["divergence"] == {"cells": 50, "disagree": 15}
    assert d["by_region"]["stable"] == {"cells": 50, "disagree": 1}


def test_linear_boundaries_of_the_load_gamma_plane_are_the_linear_analysis():
    spec = MapSpec("load-gamma", "exact", n=12)
    b = linear_boundaries(spec)
    base = spec.base
    for f, gam in zip(*b["flutter (lower)"]):
        p = base.with_(g=gam * base.k / (base.m * base.L))
        # stable just below, flutter just above: the lower flutter boundary (S2)
        assert region(p.with_(F=f * (1 - 1e-6) * base.k / base.L)) in ("stable", "divergence")
        assert region(p.with_(F=f * (1 + 1e-6) * base.k / base.L)) == "flutter"
    for f, gam in zip(*b["divergence (det K = 0)"]):
        p = base.with_(g=gam * base.k / (base.m * base.L), F=f * base.k / base.L)
        a2, a1, a0 = stability.dimensionless_coefficients(p.f, p.gamma)
        assert abs(a0) < 1e-9                 # det K = 0 on it
    la = linear_boundaries(MapSpec("load-amplitude", "exact", n=12))
    assert la["flutter"][0] == [1.0, 1.0]
    F_div = stability.divergence_load(spec.base)
    assert abs(la["divergence"][0][0] - F_div / stability.flutter_load(spec.base)) < 1e-12
