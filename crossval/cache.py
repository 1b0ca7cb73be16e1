"""Cache keys of the runner: when may a stored case or study be reused?

A case is reused when its key -- sha256 of its resolved content (parameters, state, grid,
simulators and their settings), the package versions and a fingerprint of the source that
computes it (``crossval.provenance.code_fingerprint``) -- equals the key stored beside it
(``crossval.results.ResultsDir.load_case``) and the stored record and arrays are what was
written (content hashes, schema, shapes: ``crossval.integrity``; otherwise one line says why
and the case runs again), unless the run is forced; a case with an "error" status is always
rerun. Studies likewise, with their config and their own module
in the fingerprint, and, for a study that measures the suite's cases, those cases' keys.
"""

from __future__ import annotations

import hashlib
import json
import sys

from crossval.provenance import code_fingerprint
from crossval.serialize import jsonable
from crossval.suite import CaseSpec, StudySpec, Suite


def sha256_json(obj) -> str:
    return hashlib.sha256(json.dumps(jsonable(obj), sort_keys=True).encode()).hexdigest()


def case_key(case: CaseSpec, versions: dict, fingerprint: str) -> str:
    return sha256_json({"case": case.content(), "versions": versions, "code": fingerprint})


def study_key(spec: StudySpec, versions: dict, fingerprint: str,
              case_keys: dict | None = None) -> str:
    """``case_keys``: {case name: key} of the suite's cases, for a study that measures them
    (``StudyType.needs_cases``): a rerun case reruns the study."""
    doc = {"study": spec.kind, "params": spec.params.as_dict(), "config": spec.config,
           "versions": versions, "code": fingerprint}
    if case_keys is not None:
        doc["cases"] = dict(case_keys)
    return sha256_json(doc)


def suite_keys(suite: Suite, studies: dict[str, StudySpec], versions: dict
               ) -> tuple[dict[str, str], dict[str, str]]:
    """({case name: key}, {study kind: key}) of every case and study of ``suite``."""
    fp_cases = code_fingerprint()
    keys = {c.name: case_key(c, versions, fp_cases) for c in suite.cases}
    from crossval.studies.registry import REGISTRY
    skeys = {k: study_key(s, versions, code_fingerprint(REGISTRY[k].sources),
                          keys if REGISTRY[k].needs_cases else None)
             for k, s in studies.items()}
    return keys, skeys


def reuse_cached(out, suite: Suite, keys: dict, skeys: dict
                 ) -> tuple[dict[str, dict], dict[str, dict], set[str]]:
    """(case records, study records, names reused) of the tasks ``out`` (a ``ResultsDir``)
    holds with matching keys."""
    records, study_recs, cached = {}, {}, set()
    for c in suite.cases:
        rec, why = out.load_case(c.name, keys[c.name])
        if why:  # stored, but not what was written: one line, and the case runs again
            print(f"crossval: {suite.name}: cached case '{c.name}' not reused ({why}); "
                  "recomputing it", file=sys.stderr, flush=True)
        if rec is not None:
            records[c.name] = rec
            cached.add(c.name)
    for k in skeys:
        rec, why = out.load_study(k, skeys[k])
        if why:
            print(f"crossval: {suite.name}: cached study [{k}] not reused ({why}); "
                  "recomputing it", file=sys.stderr, flush=True)
        if rec is not None:
            study_recs[k] = {**rec, "cached": True}
            cached.add(f"[{k}]")
    return records, study_recs, cached
