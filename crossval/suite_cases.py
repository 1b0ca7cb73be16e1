"""One case and one check of a suite (``crossval.suite``), built from its table and validated
field by field before anything runs: numbers and vectors with their ranges, ``[defaults]``
merged under the case (``_merge``; a ``q0`` / ``qdot0`` from ``[defaults]`` broadcast to the
case's N links, ``_link_vector``), the column and its load (``_resolve_params``: ``F`` or
``load_ratio`` of the column's own flutter load), every simulator's settings
(``_resolve_settings``), and the checks' metrics, pairs and case patterns. Every error is a
``SuiteError`` naming the file, the case and the field."""

from __future__ import annotations

import fnmatch
import functools
import math

from crossval.metrics import METRIC_UNITS
from crossval.simulators import unknown_simulator_text
from crossval.suite import (_CASE_KEYS, _CHECK_KEYS, _ENGINE_SETTING_KEYS,
                            _MODEL_SETTING_KEYS, _PARAM_KEYS, ENGINE_KEYWORDS, NAME_RULE, CaseSpec,
                            Check, SuiteError, expand_simulators, is_plain_name, metric_pairs,
                            simulator_names)
from models.column import ColumnParams, ColumnState, ParameterError, check_real
from models.engines import ENGINES, get_engine
from models.settings import METHODS, RunSettings
from reference.models import MODELS


def _type_error(file, where, fieldname, value, want) -> SuiteError:
    return SuiteError(file, where, fieldname, f"{value!r} ({type(value).__name__}) is not {want}")


def _number(file, where, fieldname, value, **bounds) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _type_error(file, where, fieldname, value, "a number")
    try:
        return check_real(fieldname, value, **bounds)
    except ParameterError as exc:
        raise SuiteError(file, where, fieldname, str(exc)) from None


def _vector2(file, where, fieldname, value, n: int = 2) -> tuple[float, ...]:
    """A list of ``n`` numbers (2, or one per link of an N-link chain)."""
    if not isinstance(value, list) or len(value) != n:
        what = f"a list of {n} numbers" + ("" if n == 2 else f" (one per link, N = {n})")
        raise _type_error(file, where, fieldname, value, what)
    return tuple(_number(file, where, f"{fieldname}[{i}]", v) for i, v in enumerate(value))


def _link_vector(file, where, fieldname, value, n: int, from_defaults: bool) -> tuple[float, ...]:
    """A per-link vector of a case (``q0``, ``qdot0``): ``n`` numbers. A value the case takes
    from ``[defaults]`` is broadcast to its ``n`` links when it holds one number or equal
    numbers (``qdot0 = [0.0, 0.0]`` fits every N); any other length is an error saying the
    value came from ``[defaults]``."""
    if not from_defaults or not isinstance(value, list) or len(value) in (0, n):
        return _vector2(file, where, fieldname, value, n)
    entries = tuple(_number(file, where, f"{fieldname}[{i}]", v) for i, v in enumerate(value))
    if all(v == entries[0] for v in entries):
        return (entries[0],) * n
    raise SuiteError(file, where, fieldname, f"{value!r} (from [defaults]) has {len(value)} "
                     f"different entries and cannot be broadcast to this case's N = {n} links: "
                     f"set {fieldname} in the case ({n} numbers, one per link) or give "
                     f"[defaults] one value for every link (e.g. [{entries[0]!r}])")


def _check_keys(file, where, table, allowed, prefix=""):
    if not isinstance(table, dict):
        raise _type_error(file, where, prefix.rstrip(".") or "table", table, "a table")
    for key in table:
        if key not in allowed:
            raise SuiteError(file, where, f"{prefix}{key}", f"unknown key; allowed: "
                             f"{', '.join(sorted(allowed))}")


def _merge(defaults: dict, case: dict) -> dict:
    """Case over defaults; ``params`` and ``settings`` (and each simulator's) key by key."""
    out = {k: v for k, v in defaults.items()}
    for key, value in case.items():
        if key == "params" and isinstance(value, dict) and isinstance(out.get("params"), dict):
            base = dict(out["params"])
            if "F" in value or "load_ratio" in value:
                base.pop("F", None)
                base.pop("load_ratio", None)
            base.update(value)
            out["params"] = base
        elif key == "settings" and isinstance(value, dict) and isinstance(out.get("settings"), dict):
            merged = {s: dict(v) if isinstance(v, dict) else v for s, v in out["settings"].items()}
            for sim, sv in value.items():
                if isinstance(sv, dict) and isinstance(merged.get(sim), dict):
                    merged[sim] = {**merged[sim], **sv}
                else:
                    merged[sim] = sv
            out["settings"] = merged
        else:
            out[key] = value
    return out


@functools.lru_cache(maxsize=1024)
def _flutter_load_at_zero(base: ColumnParams) -> float | None:
    """The flutter load of a column (F = 0), once per distinct column: the cases of a suite
    mostly share theirs, and validating them stays linear in their number."""
    from reference.stability import flutter_load  # any column: N links, dampers included
    return flutter_load(base)


def _resolve_params(file, where, table) -> tuple[ColumnParams, float | None, float | None]:
    """params table -> (ColumnParams with F in N, flutter load, load ratio). The flutter load
    is the column's own, N links and dampers included (``reference.stability.flutter_load``)."""
    _check_keys(file, where, table, _PARAM_KEYS, "params.")
    if "F" in table and "load_ratio" in table:
        raise SuiteError(file, where, "params.load_ratio", "give either F (N) or load_ratio "
                         "(F / flutter load), not both")
    values = {}
    for key, val in table.items():
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise _type_error(file, where, f"params.{key}", val, "a number")
        values[key] = val
    ratio = values.pop("load_ratio", None)
    try:
        base = ColumnParams(**values)
    except ParameterError as exc:
        raise SuiteError(file, where, f"params.{exc.field}", str(exc)) from None
    fl = _flutter_load_at_zero(base.with_(F=0.0))
    if ratio is not None:
        ratio = _number(file, where, "params.load_ratio", ratio, lower=0.0, strict=False)
        if fl is None:
            raise SuiteError(file, where, "params.load_ratio", f"load_ratio = {ratio!r}: this "
                             f"column (gamma = {base.gamma:.4g}) has no flutter load; give F in N")
        params = base.with_(F=ratio * fl)
    else:
        params = base
        ratio = params.F / fl if fl else None
    return params, fl, ratio


def _resolve_settings(file, where, sims, table, t_end, dt_out, max_angle) -> dict[str, RunSettings]:
    if not isinstance(table, dict):
        raise _type_error(file, where, "settings", table, "a table of simulator -> table")
    names = simulator_names()
    for sim in table:
        if sim not in names:
            raise SuiteError(file, where, f"settings.{sim}", f"{unknown_simulator_text(sim)}; "
                             f"allowed: {', '.join(names)}")
    out = {}
    for sim in sims:
        st = table.get(sim, {})
        allowed = _MODEL_SETTING_KEYS if sim in MODELS else _ENGINE_SETTING_KEYS
        _check_keys(file, where, st, allowed, f"settings.{sim}.")
        kw = {}
        for key in ("dt", "rtol", "atol", "max_wall_time"):
            if key in st:
                kw[key] = _number(file, where, f"settings.{sim}.{key}", st[key], lower=0.0)
        if "max_steps" in st:
            if isinstance(st["max_steps"], bool) or not isinstance(st["max_steps"], int):
                raise _type_error(file, where, f"settings.{sim}.max_steps", st["max_steps"],
                                  "an integer")
            kw["max_steps"] = st["max_steps"]
        if "method" in st:
            if st["method"] not in METHODS:
                raise SuiteError(file, where, f"settings.{sim}.method",
                                 f"{st['method']!r}: must be one of {', '.join(METHODS)}")
            kw["method"] = st["method"]
        if sim in ENGINES and "dt" not in kw:
            _check_engine_default_step(file, where, sim, t_end)
        if sim in MODELS:
            # the analytic models output on the case's grid; RK4 steps on its own dt
            if kw.get("method") != "RK4":
                kw["dt"] = dt_out
            elif "dt" not in kw:
                raise SuiteError(file, where, f"settings.{sim}.dt", "method RK4 needs a step dt (s)")
        try:
            out[sim] = RunSettings(t_end=t_end, max_angle=max_angle, **kw)
        except ParameterError as exc:
            raise SuiteError(file, where, f"settings.{sim}.{exc.field}", str(exc)) from None
    return out


def _check_engine_default_step(file, where, sim: str, t_end: float) -> None:
    """A fixed-step engine without a ``dt`` runs on its own default step: check the output
    size it gives here, before any engine starts (the engine module is imported)."""
    from models.engines import get_engine
    cls = get_engine(sim)
    if getattr(cls, "step_kind", None) == "fixed" and getattr(cls, "default_dt", None):
        try:
            RunSettings(t_end=t_end, dt=min(cls.default_dt, t_end))
        except ParameterError as exc:
            raise SuiteError(file, where, f"settings.{sim}.dt", f"{sim}'s default step "
                             f"{cls.default_dt:g} s: {exc}") from None


def _check_chain_simulators(file, where, sims, params) -> None:
    """Every simulator of an N != 2 case must build that chain (the paper's model and engines
    limited to the two-bar column do not): SuiteError naming ``simulators`` otherwise."""
    for s in sims:
        try:
            if s in MODELS:
                MODELS[s](params)
            else:
                get_engine(s)().check_links(params)
        except ParameterError as exc:
            raise SuiteError(file, where, "simulators", f"{s!r} cannot run N = {params.N}: "
                             f"{exc}") from None


def _build_case(file, raw: dict, defaults: dict, index: int) -> CaseSpec:
    name = raw.get("name")
    where = f"case #{index + 1}"
    if name is None:
        raise SuiteError(file, where, "name", "missing field (every [[case]] needs a name)")
    if not is_plain_name(name):
        raise SuiteError(file, where, "name", f"{name!r}: {NAME_RULE} (it names the case's "
                         "files)")
    where = f"case '{name}'"
    _check_keys(file, where, raw, _CASE_KEYS)
    spec = _merge(defaults, raw)
    for req in ("simulators", "t_end", "dt_out", "q0"):
        if req not in spec:
            raise SuiteError(file, where, req, "missing field (set it in the case or in [defaults])")
    desc = spec.get("description", "")
    if not isinstance(desc, str):
        raise _type_error(file, where, "description", desc, "a string")
    sims = spec["simulators"]
    if not isinstance(sims, list) or not sims or not all(isinstance(s, str) for s in sims):
        raise _type_error(file, where, "simulators", sims, "a non-empty list of names")
    names = simulator_names()
    for s in sims:
        if s not in names and s not in ENGINE_KEYWORDS:
            raise SuiteError(file, where, "simulators", f"{unknown_simulator_text(s)}; "
                             f"allowed: {', '.join(names)}, or the keywords "
                             f"{', '.join(ENGINE_KEYWORDS)}")
    listed = sims
    sims = expand_simulators(sims)
    if len(set(sims)) != len(sims):
        twice = sorted({s for s in sims if sims.count(s) > 1})
        raise SuiteError(file, where, "simulators", f"{listed!r} names a simulator twice "
                         f"({', '.join(twice)}" + (", through a keyword)" if listed != sims
                                                   else ")"))
    t_end = _number(file, where, "t_end", spec["t_end"], lower=0.0, unit="s")
    dt_out = _number(file, where, "dt_out", spec["dt_out"], lower=0.0, upper=t_end, unit="s")
    max_angle = _number(file, where, "max_angle", spec.get("max_angle", math.pi), lower=0.0,
                        unit="rad")
    params, fl, ratio = _resolve_params(file, where, spec.get("params", {}))
    if params.N != 2:
        _check_chain_simulators(file, where, sims, params)
    q0 = _link_vector(file, where, "q0", spec["q0"], params.N, "q0" not in raw)
    qdot0 = _link_vector(file, where, "qdot0", spec.get("qdot0", [0.0] * params.N), params.N,
                         "qdot0" not in raw)
    try:
        state0 = ColumnState(q=q0, qdot=qdot0)
    except ParameterError as exc:
        raise SuiteError(file, where, exc.field, str(exc)) from None
    if max(abs(v) for v in q0) >= max_angle:
        raise SuiteError(file, where, "q0", f"{list(q0)!r}: must lie inside |q| < max_angle = "
                         f"{max_angle:g} rad")
    settings = _resolve_settings(file, where, sims, spec.get("settings", {}), t_end, dt_out,
                                 max_angle)
    gw = None
    if "growth_window" in spec:
        gw = _vector2(file, where, "growth_window", spec["growth_window"])
        if not (0.0 <= gw[0] < gw[1] <= max_angle):
            raise SuiteError(file, where, "growth_window", f"{list(gw)!r}: must be [lo, hi] rad "
                             f"with 0 <= lo < hi <= max_angle = {max_angle:g}")
    expect_error = spec.get("expect_error", False)
    if not isinstance(expect_error, bool):
        raise _type_error(file, where, "expect_error", expect_error, "true or false")
    return CaseSpec(name=name, description=desc, params=params, flutter_load=fl, load_ratio=ratio,
                    state0=state0, t_end=t_end, dt_out=dt_out, max_angle=max_angle,
                    simulators=tuple(sims), settings=settings, growth_window=gw,
                    expect_error=expect_error)


def _build_check(file, raw, index: int, cases: tuple[CaseSpec, ...]) -> Check:
    where = f"[[checks]] #{index + 1}"
    _check_keys(file, where, raw, _CHECK_KEYS)
    for req in ("metric", "a", "b"):
        if req not in raw:
            raise SuiteError(file, where, req, "missing field")
    metric, a, b = raw["metric"], raw["a"], raw["b"]
    if metric not in METRIC_UNITS:
        raise SuiteError(file, where, "metric", f"unknown metric {metric!r}; allowed: "
                         f"{', '.join(METRIC_UNITS)}")
    names = simulator_names()
    for key, sim in (("a", a), ("b", b)):
        if sim not in names:
            raise SuiteError(file, where, key, f"{unknown_simulator_text(sim)}; allowed: "
                             f"{', '.join(names)}")
    if "max" not in raw and "min" not in raw:
        raise SuiteError(file, where, "max", "missing field (a check needs max, min or both)")
    lim = {k: _number(file, where, k, raw[k]) for k in ("max", "min") if k in raw}
    patterns = raw.get("cases")
    if patterns is not None:
        if isinstance(patterns, str):
            patterns = [patterns]
        if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
            raise _type_error(file, where, "cases", patterns, "a list of case names or patterns")
        patterns = tuple(patterns)
    check = Check(metric=metric, a=a, b=b, cases=patterns, index=index, **lim)
    targeted = [c for c in cases if check.applies_to(c.name)]
    if patterns is not None:
        for p in patterns:
            if not any(fnmatch.fnmatchcase(c.name, p) for c in cases):
                raise SuiteError(file, where, "cases", f"{p!r} matches no case")
    if not any((a, b) in metric_pairs(c.simulators) for c in targeted):
        raise SuiteError(file, where, "a", f"pair {a} vs {b} is not compared in any case it "
                         f"targets; compared pairs are each engine vs exact, engine vs engine, "
                         f"and paper/consistent/linear vs exact and vs each engine")
    return check
