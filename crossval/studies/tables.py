"""The study tables of a suite file: each registered study (``crossval.studies.registry``)
is a table ``[name]`` whose keys its config dataclass declares; ``build_study`` validates one
(used by ``crossval.suite.build_suite``)."""

from __future__ import annotations

from crossval.studies.registry import REGISTRY

#: the study tables: name -> ``crossval.studies.registry.StudyType`` (module, run function,
#: config dataclass or None for a dict-configured study checked against the module's
#: DEFAULT_CONFIG, as the truncation study is: ``crossval.truncation.resolve_config``)
STUDIES = REGISTRY


def study_config_class(kind: str):
    """The study's config dataclass, or None (a dict-configured study, module not importable,
    or no such class)."""
    return STUDIES[kind].config_class()


def study_result_class(kind: str):
    """The study's typed result class (a ``crossval.records.Record``), or None (module not
    importable or no such class)."""
    return STUDIES[kind].result_class()


def _study_attr(kind: str, attr: str):
    return STUDIES[kind].module_attr(attr)


def build_study(file, kind: str, raw, defaults: dict):
    """A study table of a suite file -> ``crossval.suite.StudySpec``: an optional ``params``
    table (merged over ``[defaults].params``), the optional ``budget`` table (``max_wall_time``,
    ``max_steps``: ``crossval.study_budget``; a key of it that the study's registry entry lists
    in ``budget_replaced`` is refused, naming the study's own key to use instead) and the
    study's own config, validated by its config dataclass when the module offers one
    (``SuiteError`` naming file, table, key)."""
    import dataclasses

    from crossval.suite import StudySpec, SuiteError
    from crossval.suite_cases import _check_keys, _merge, _resolve_params, _type_error
    from models.column import ParameterError
    where = f"[{kind}]"
    if not isinstance(raw, dict):
        raise _type_error(file, where, kind, raw, "a table")
    from crossval.study_budget import BUDGET_TABLE, StudyBudget
    config = {k: v for k, v in raw.items() if k not in ("params", BUDGET_TABLE)}
    cls = study_config_class(kind)
    # a budget key the study's own table replaces (``StudyType.budget_replaced``, e.g. [map]
    # max_wall_time, which keeps the cells computed by then) is refused
    replaced = dict(STUDIES[kind].budget_replaced)
    for key in raw.get(BUDGET_TABLE) if isinstance(raw.get(BUDGET_TABLE), dict) else ():
        if key in replaced:
            raise SuiteError(file, where, f"{BUDGET_TABLE}.{key}", f"not taken in "
                             f"[{kind}.{BUDGET_TABLE}]; use {replaced[key]} in [{kind}] "
                             "instead (docs/suite-schema.md)")
    try:
        budget = StudyBudget.from_table(raw.get(BUDGET_TABLE))
    except ParameterError as exc:
        field = exc.field if exc.field == BUDGET_TABLE else f"{BUDGET_TABLE}.{exc.field}"
        raise SuiteError(file, where, field, str(exc)) from None
    table = dict(defaults.get("params", {}))
    if "params" in raw:
        if not isinstance(raw["params"], dict):
            raise _type_error(file, where, "params", raw["params"], "a table")
        table = _merge({"params": table}, {"params": raw["params"]})["params"]
    params, _, _ = _resolve_params(file, where, table)
    defaults_table = _study_attr(kind, "DEFAULT_CONFIG")
    if cls is None and isinstance(defaults_table, dict):
        # a dict-configured study: the keys of its DEFAULT_CONFIG, and each value of the same
        # kind (number, bool, list, string) as the default (None defaults accept anything)
        _check_keys(file, where, config, set(defaults_table))
        for key, val in config.items():
            want = defaults_table[key]
            if want is None:
                continue
            kinds = ((bool,) if isinstance(want, bool) else (int, float)
                     if isinstance(want, (int, float)) else (list, tuple)
                     if isinstance(want, (list, tuple)) else (type(want),))
            if not isinstance(val, kinds) or (isinstance(val, bool) and bool not in kinds):
                raise _type_error(file, where, key, val, f"of the same kind as the default "
                                  f"{want!r}")
    if cls is not None and dataclasses.is_dataclass(cls):
        allowed = {f.name for f in dataclasses.fields(cls) if f.init} - {"params"}
        _check_keys(file, where, config, allowed)
        try:
            cls(**config)
        except ParameterError as exc:
            raise SuiteError(file, where, exc.field, str(exc)) from None
        except (TypeError, ValueError) as exc:
            raise SuiteError(file, where, getattr(exc, "field", kind), str(exc)) from None
    validator = _study_attr(kind, "validate_config")
    if callable(validator):
        try:
            validator(config)
        except ParameterError as exc:
            raise SuiteError(file, where, exc.field, str(exc)) from None
    return StudySpec(kind=kind, params=params, config=config, budget=budget)


def check_study_cases(file, studies: dict, cases) -> None:
    """Every case a study's config names (its ``case_names()``) is a case of the suite, and
    the config's own ``check_cases(specs)`` accepts them (``SuiteError`` naming file, table,
    field and the suite's cases otherwise)."""
    import dataclasses

    from crossval.suite import SuiteError
    from models.column import ParameterError
    specs = {c.name: c for c in cases}
    for kind, spec in studies.items():
        cls = study_config_class(kind)
        if cls is None or not dataclasses.is_dataclass(cls) or not hasattr(cls, "case_names"):
            continue
        config = cls(**spec.config)
        for field, name in config.case_names():
            if name not in specs:
                raise SuiteError(file, f"[{kind}]", field, f"names case {name!r}, which is not "
                                 f"a case of the suite (cases: {', '.join(specs)})")
        if hasattr(config, "check_cases"):
            try:
                config.check_cases(specs)
            except ParameterError as exc:
                raise SuiteError(file, f"[{kind}]", exc.field, str(exc)) from None
