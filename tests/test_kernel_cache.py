"""The specialized batch kernel is compiled once per machine, not once per process.

Theory: the generated kernel file (``reference.kernel_cache``) defines every function of the
kernel in a real file with ``cache=True``, so numba writes their machine code beside it and
a later process loads it: in that process numba's dispatcher statistics count cache hits
and NO cache misses (a miss is a compile). Measured by those counts, never by a time. The
generated kernel performs the generic kernel's operations in the same order: same bits.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reference.batch as batch

pytestmark = pytest.mark.skipif(not batch.numba_available(), reason="numba not installed")
ROOT = Path(__file__).resolve().parents[1]

#: one process: the specialized kernel on a few members, numba's counts of the generated
#: module, and the automatic choice for a batch far too small to pay for a compile
SCRIPT = r"""
import json
import numpy as np
from reference import kernel_cache
from reference.batch import _check_specialize, integrate_batch
from reference.models import ExactModel
from models.column import ColumnParams
auto_before = _check_specialize(None, 1, 1.0, {ExactModel})
cached_before = kernel_cache.is_cached(ExactModel)
states = np.array([[0.1, 0.1, 0.0, 0.0], [0.3, -0.1, 0.0, 0.0]])
params = [ColumnParams(F=50.0), ColumnParams(F=150.0, g=0.0)]
t = np.linspace(0.0, 1.0, 11)
spec = integrate_batch("exact", params, states, t, specialize=True, workers=1)
gen = integrate_batch("exact", params, states, t, specialize=False, workers=1)
from reference._batch_numba import get_terms
term_hits = sum(c.cache_hits for c in get_terms(ExactModel))
print(json.dumps({"term_hits": term_hits, "auto_before": auto_before, "cached_before": cached_before,
                  "specialized": spec.settings["specialized"],
                  "same_bits": bool(np.array_equal(np.ma.getdata(spec.y), np.ma.getdata(gen.y))),
                  **kernel_cache.compile_counts(ExactModel)}))
"""


def _process(cache: Path | None) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    if cache is not None:
        env["CROSSVAL_KERNEL_CACHE"] = str(cache)
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_kernel_without_compiling():
    """The machine's cache folder: the first process compiles only if nothing is cached yet;
    the second finds everything (hits, zero misses) and the automatic choice takes the
    specialized kernel for a one-member batch, whose compile would never pay."""
    from reference.kernel_cache import cache_dir
    folder = cache_dir()
    while not folder.exists():
        folder = folder.parent
    if not os.access(folder, os.W_OK):
        pytest.skip(f"the kernel cache folder {cache_dir()} cannot be written here (the batch "
                    "path then falls back to the in-process kernel; the cold test covers a tmp folder)")
    _process(None)
    second = _process(None)
    assert second["specialized"] and second["same_bits"]
    assert second["misses"] == 0 and second["hits"] >= 1, second
    assert second["cached_before"] and second["auto_before"]
    # the generic kernel's four term cfuncs (reference.kernel_cache.term_cfunc) are loaded
    # from their generated files too: four cache hits, no compile
    assert second["term_hits"] == 4, second


@pytest.mark.slow
def test_cold_cache_compiles_once(tmp_path):
    """An empty cache folder: the first process compiles (misses > 0) and the automatic
    choice stays generic for a small batch; the second compiles nothing."""
    first = _process(tmp_path)
    assert not first["cached_before"] and not first["auto_before"]
    assert first["misses"] > 0 and first["specialized"] and first["same_bits"]
    second = _process(tmp_path)
    assert second["misses"] == 0 and second["hits"] >= 1 and second["auto_before"], second
    assert len(list(tmp_path.glob("kernel_exactmodel_*.py"))) == 1


def test_generated_kernel_changes_with_a_monkeypatched_coefficient(monkeypatch):
    """The file's key covers the numbers the terms read: a changed coefficient of the paper's
    model is a new file, never the old kernel."""
    from reference import kernel_cache
    from reference.models import paper
    key0, text0 = kernel_cache.generated_source(paper.PaperModel)
    monkeypatch.setattr(paper, "FOLLOWER_CUBE", 0.2)
    key1, text1 = kernel_cache.generated_source(paper.PaperModel)
    assert key1 != key0 and "FOLLOWER_CUBE = 0.2" in text1 and "FOLLOWER_CUBE = 0.16666666666666666" in text0


def test_a_term_reading_a_function_falls_back(tmp_path, monkeypatch):
    """Terms that read a global function cannot be written out: ``kernel_for`` says so and
    the batch path runs the in-process specialized kernel (same bits as the generic)."""
    from reference import kernel_cache
    from reference.models import paper
    monkeypatch.setattr(paper, "FOLLOWER_CUBE", np.float64)   # not a number: a type
    kernel, why = kernel_cache.kernel_for(paper.PaperModel)
    assert kernel is None and "FOLLOWER_CUBE" in why


def test_term_cfunc_file_changes_with_a_monkeypatched_coefficient(monkeypatch):
    """The generic kernel's term cfuncs: one generated file per function and the numbers it
    reads -- a changed coefficient is a new file and a new cfunc, never the old one; the
    error budget's hybrid models get the very cfuncs of the models they take terms from."""
    from reference import _batch_numba as bn
    from reference import kernel_cache
    from reference.models import ExactModel, paper
    from crossval.truncation import hybrid_model
    path0, key0, text0 = kernel_cache.term_source(paper.PaperModel, "follower", "float64(float64, float64)")
    before = bn.get_terms(paper.PaperModel)
    monkeypatch.setattr(paper, "FOLLOWER_CUBE", 0.2)
    path1, key1, text1 = kernel_cache.term_source(paper.PaperModel, "follower", "float64(float64, float64)")
    assert key1 != key0 and path1 != path0
    assert "FOLLOWER_CUBE = 0.2" in text1 and "FOLLOWER_CUBE = 0.16666666666666666" in text0
    after = bn.get_terms(paper.PaperModel)
    assert after[3] is not before[3] and after[:3] == before[:3]
    # the follower term's value at (0.3, -0.2) with the planted 0.2 is the cfunc's
    import ctypes
    f = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double, ctypes.c_double)(after[3].address)
    assert f(0.3, -0.2) == paper.PaperModel.follower(0.3, -0.2)
    monkeypatch.undo()
    hybrid = hybrid_model({"coupling"})
    shared = bn.get_terms(hybrid)
    exact, pap = bn.get_terms(ExactModel), bn.get_terms(paper.PaperModel)
    assert all(s is exact[i] or s is pap[i] for i, s in enumerate(shared))
