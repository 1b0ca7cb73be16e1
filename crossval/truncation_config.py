"""The truncation study's settings (the suite's ``[truncation]`` table): the default
integration and fit constants, the default configuration, its resolution and its validation
before anything runs (``crossval.suite`` calls ``validate_config`` while validating a
suite, through ``crossval.truncation``)."""

from __future__ import annotations

import copy
import math

import numpy as np

from models.column import ParameterError, check_real

DEFAULT_T_END = 10.0       # s, about 6 periods of the lower mode of the default column
DEFAULT_RTOL = 1e-12       # DOP853 tolerance of the sweep runs (atol = rtol * amplitude)
DEFAULT_DT_OUT = 0.002     # s, output grid: omega_2 dt = 0.03 for the default column, so the
                           # sampled max of an error oscillation is within (omega dt)^2/8 ~ 1e-4

#: order fit ("small-amplitude range"): sweep points with
#:   rel_max_err >= FIT_REL_FLOOR_FACTOR * rtol   (the two runs' integration errors, of order
#:                                                 rtol relative, stay below ~0.1 % of it), and
#:   rel_max_err <= FIT_REL_CAP                   (error << amplitude: the error stays linear in
#:                                                 the neglected terms; beyond, the phase drift
#:                                                 saturates it near 2a and the slope drops), and
#:   a <= FIT_A_MAX                               (the next Maclaurin terms, ~a^2/20 relative,
#:                                                 stay below ~0.2 %)
FIT_REL_FLOOR_FACTOR = 1e3
FIT_REL_CAP = 1e-2
FIT_A_MAX = 0.2            # rad

#: validity amplitudes are searched for up to this amplitude (rad, ~29 deg): beyond it the
#: cubic Maclaurin series itself is off by > 0.26 % (sin 0.5 vs 0.5 - 0.5^3/6) and the
#: column is far from the small-deflection regime the cubic model is meant for
VALIDITY_A_MAX = 0.5
VALIDITY_RTOL = 1e-10      # thresholds are >= 1e-3 relative: 1e-10 integration error is ample
VALIDITY_XTOL_REL = 1e-5   # brentq relative tolerance on the amplitude

BACKBONE_T_END = 8.0       # s, about 5 periods of the lower mode of the default column


# -- the configuration ------------------------------------------------------------------
DEFAULT_CONFIG: dict = {
    "load_fractions": [0.5],               # F as fractions of each variant's flutter load
    "gravity": [True, False],              # self-weight on (params.g) / off (g = 0)
    "t_end": DEFAULT_T_END,                # s, error measured over [0, t_end]
    "rtol": DEFAULT_RTOL,
    "dt_out": DEFAULT_DT_OUT,
    "shape": [1.0, 1.0],                   # q0 = a * shape for sweep, budget, validity
    "sweep_amplitudes": np.geomspace(0.002, 0.5, 10).tolist(),
    "models": ["paper", "consistent", "linear"],
    "budget_amplitude": 0.1,
    "validity_thresholds": [0.01, 0.10],
    "validity_a_max": VALIDITY_A_MAX,
    "backbone_amplitudes": [0.01, 0.05, 0.1, 0.2, 0.3],
    "backbone_t_end": BACKBONE_T_END,
    "include_engines": True,
    "engines": None,                       # None: every registered engine
    "engine_amplitudes": [0.05, 0.2],      # engines are expensive: two amplitudes
}


def resolve_config(config: dict | None) -> dict:
    """``DEFAULT_CONFIG`` updated with ``config`` (unknown keys and load fractions outside
    [0, 1) raise ParameterError): the configuration the study runs with."""
    cfg = copy.deepcopy(DEFAULT_CONFIG)
    for key, val in (config or {}).items():
        if key not in cfg:
            raise ParameterError("config", key, "unknown key; allowed: " + ", ".join(cfg))
        cfg[key] = val
    for frac in cfg["load_fractions"]:
        if check_real("load_fractions", frac, lower=0.0, strict=False, upper=1.0) >= 1.0:
            raise ParameterError("load_fractions", frac, "must be >= 0 and < 1 (below flutter)")
    return cfg


def _numbers(key, values, lower, upper, strict_upper=False, n=None) -> None:
    """Each of ``values`` a finite number in (lower, upper]; a non-empty list (of n)."""
    if not isinstance(values, (list, tuple)) or not values or (n is not None and len(values) != n):
        raise ParameterError(key, values, f"must be a non-empty list{f' of {n}' if n else ''} "
                             "of numbers")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(key, v, "must be a number")
        x = check_real(key, v, lower=lower, upper=upper)
        if strict_upper and x >= upper:
            raise ParameterError(key, v, f"must be > {lower:g} and < {upper:g}")


def validate_config(config: dict | None) -> dict:
    """The study's configuration checked key by key before anything runs (``crossval.suite``
    calls it while validating a suite): ParameterError naming the key and its range."""
    from reference.models import MODELS
    cfg = resolve_config(config)
    for key in ("t_end", "backbone_t_end"):
        check_real(key, cfg[key], lower=0.0, unit="s")
    check_real("rtol", cfg["rtol"], lower=0.0, upper=0.1)
    check_real("dt_out", cfg["dt_out"], lower=0.0, upper=cfg["t_end"], unit="s")
    _numbers("sweep_amplitudes", cfg["sweep_amplitudes"], 0.0, math.pi)
    _numbers("backbone_amplitudes", cfg["backbone_amplitudes"], 0.0, math.pi)
    _numbers("engine_amplitudes", cfg["engine_amplitudes"], 0.0, math.pi)
    _numbers("validity_thresholds", cfg["validity_thresholds"], 0.0, 1.0, strict_upper=True)
    _numbers("shape", cfg["shape"], -10.0, 10.0, n=2)
    check_real("budget_amplitude", cfg["budget_amplitude"], lower=0.0, upper=math.pi)
    check_real("validity_a_max", cfg["validity_a_max"], lower=0.0, upper=math.pi)
    if not isinstance(cfg["load_fractions"], (list, tuple)) or not cfg["load_fractions"]:
        raise ParameterError("load_fractions", cfg["load_fractions"], "must be a non-empty list")
    if not isinstance(cfg["gravity"], (list, tuple)) or not cfg["gravity"] or not all(
            isinstance(g, bool) for g in cfg["gravity"]):
        raise ParameterError("gravity", cfg["gravity"], "must be a non-empty list of true/false")
    models = cfg["models"]
    if not isinstance(models, (list, tuple)) or not models or any(m not in MODELS or m == "exact"
                                                                   for m in models):
        raise ParameterError("models", models, "must be a non-empty list of the models "
                             f"{', '.join(m for m in MODELS if m != 'exact')}")
    if cfg["engines"] is not None:
        from models.engines import ENGINES
        if not isinstance(cfg["engines"], (list, tuple)) or any(e not in ENGINES
                                                                for e in cfg["engines"]):
            raise ParameterError("engines", cfg["engines"], "must be a list of the engines "
                                 f"{', '.join(ENGINES)}")
    return cfg
