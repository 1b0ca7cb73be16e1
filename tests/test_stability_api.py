"""The one linear-stability API (``reference.stability``): any column, its N and its dampers
as input, answers with the derivation that holds for it, bit for bit.

Prediction: the API adds no arithmetic of its own, so for an undamped two-bar column every
function returns exactly the coalescence analysis (S1, S2: ``undamped_*``), for a damped one
exactly the Hurwitz analysis of ``reference.damped_stability`` with the column's joint
dampers, and for N != 2 exactly the chain's (Eq. C5) -- compared with ``==`` / array
equality, no tolerance. The names kept for older callers (``damped_stability.flutter_load``,
``classify`` and ``modal_summary`` without a damping matrix) are the API's.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.column import DEFAULT_COLUMN
from reference import damped_stability as ds
from reference import stability as st
from reference.continuum import chain

UNDAMPED = DEFAULT_COLUMN
DAMPED = DEFAULT_COLUMN.with_(c1=0.3, c2=0.2)
GENERAL = DEFAULT_COLUMN.with_(mu=3.0, kappa=0.5)
CHAIN = DEFAULT_COLUMN.with_(N=4, g=0.0)
DAMPED_CHAIN = CHAIN.with_(c1=0.3, c2=0.2)


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("params", [UNDAMPED, GENERAL, UNDAMPED.with_(F=300.0)],
                         ids=["paper", "general", "flutter"])
def test_undamped_two_bar_column_is_the_coalescence_analysis(params):
    for name in ("state_matrix", "eigenvalues", "classify", "flutter_load", "modal_summary"):
        assert _same(getattr(st, name)(params), getattr(st, f"undamped_{name}")(params)), name


@pytest.mark.parametrize("params", [DAMPED, DAMPED.with_(F=250.0), GENERAL.with_(c1=0.1)],
                         ids=["damped", "damped-flutter", "general-damped"])
def test_damped_two_bar_column_is_the_hurwitz_analysis(params):
    C = ds.damping_matrix(params)
    assert _same(st.state_matrix(params), ds.state_matrix(params, C))
    assert _same(st.eigenvalues(params), ds.eigenvalues(params, C))
    assert st.classify(params) == ds.classify(params, C)
    assert st.modal_summary(params) == ds.modal_summary(params, C)
    assert st.flutter_load(params) == ds.flutter_load_for_damping(params)
    # the damped load differs from the undamped coalescence (the destabilization paradox)
    assert st.flutter_load(params) != st.undamped_flutter_load(params)


@pytest.mark.parametrize("params", [CHAIN, DAMPED_CHAIN, CHAIN.with_(F=90.0)],
                         ids=["chain", "damped-chain", "chain-flutter"])
def test_chain_is_the_chain_analysis(params):
    assert _same(st.state_matrix(params), chain.state_matrix_si(params))
    assert _same(st.eigenvalues(params), chain.eigenvalues_si(params))
    assert st.classify(params) == chain.classify(params)
    assert st.flutter_load(params) == chain.flutter_load_si(params)
    assert st.state_matrix(params).shape == (8, 8)
    ms = st.modal_summary(params)
    assert ms.classification == st.classify(params) and len(ms.eigenvalues) == 8


@pytest.mark.parametrize("params", [UNDAMPED, DAMPED, CHAIN, DAMPED_CHAIN])
def test_the_names_kept_for_older_callers_are_the_api(params):
    assert ds.flutter_load(params) == st.flutter_load(params)
    assert ds.classify(params) == st.classify(params)
    assert ds.modal_summary(params) == st.modal_summary(params)


def test_report_covers_every_column():
    """One report for every column; the flutter load it states is the API's."""
    for params in (UNDAMPED, DAMPED, CHAIN):
        rep = st.report(params)
        assert rep["flutter_load"] == st.flutter_load(params)
        assert rep["n_links"] == params.N and rep["classification"] == st.classify(params)
    assert st.report(DAMPED)["flutter_load_undamped"] == st.undamped_flutter_load(DAMPED)
