"""Linear stability of the straight column under the follower force: ONE API for every column
the project models, the two-bar column (the paper's and the general mu, kappa, J), with or
without joint dampers, and the N-link chain.

    state_matrix(params)   A of y' = A y about the straight column, (2N, 2N), SI
    eigenvalues(params)    its eigenvalues s (1/s), (2N,), sorted by imaginary then real part
    classify(params)       "stable", "flutter" or "divergence"
    flutter_load(params)   the lowest F (N) of flutter from a stable column, or None
    modal_summary(params)  frequencies, growth rates and eigenvalues at the given load
    report(params, damping_limit=None)
                           everything ``crossval stability`` prints, with the Hopf normal
                           form (``reference.hopf``) wherever the flutter is a Hopf point

The column (its N, its dampers c1, c2) picks the derivation that answers:

* the two-bar column without dampers: this module's ``undamped_*`` functions below (S1, S2:
  the coalescence of two squared frequencies), which also hold the two-bar boundaries,
  closed forms and maps (``flutter_boundaries``, ``divergence_load``, ``frequency_paths``,
  ``stability_map``, ...);
* with joint dampers: ``reference.damped_stability`` (Hurwitz boundary R7-R9, closed forms
  D1, D2 for the paper's column);
* the N-link chain (N != 2, damped or not): ``reference.continuum.chain`` (Eq. C5).

The undamped two-bar column
---------------------------

Linearized equations (``reference.models.linear``):

    M q'' + K(F) q = 0,   M = m L^2 [[3, 1], [1, 1]],
    K(F) = [[2k - 3mgL - F L, -k + F L], [-k, k - mgL]]        (circulatory: K not symmetric)

With q = v exp(s t) and lambda = -s^2 = omega^2, det(K - lambda M) = 0 gives, in the
dimensionless groups f = F L/k, gamma = m g L/k and Lambda = lambda m L^2/k,

    2 Lambda^2 + (2 f + 6 gamma - 7) Lambda + (3 gamma^2 - 5 gamma + f gamma + 1) = 0.   (S1)

* Flutter (coalescence of the two frequencies, complex Lambda) where the discriminant
  4 f^2 + (16 gamma - 28) f + (12 gamma^2 - 44 gamma + 41) of (S1) is negative, i.e. for

    f_flutter = 7/2 - 2 gamma - sqrt((1 - gamma)(2 - gamma)) < f < 7/2 - 2 gamma + sqrt(...)  (S2)

  At gamma = 0 this is Ziegler's (7/2 - sqrt 2) k/L.
* Divergence (static buckling, a real Lambda through zero) where the constant term of (S1)
  vanishes: f_div = 5 - 3 gamma - 1/gamma (gamma > 0). At gamma = 0 there is none
  (Ziegler's paradox: the static criterion finds no critical follower load). The constant
  term grows with f (slope gamma >= 0), so the follower load never *causes* divergence: for
  gamma > (5 - sqrt 13)/6 the column buckles under its own weight at F = 0 and f_div is the
  load above which the follower force re-stabilises it (``divergence_boundaries``);
  ``static_buckling_load`` (Euler's static criterion) is therefore None for every g >= 0.
* Beyond the upper flutter boundary f = 7/2 - 2 gamma + sqrt((1 - gamma)(2 - gamma)) the two
  roots are real and negative: divergence. ``divergence_load`` is the lowest load of the
  divergence regime, reached either way (for the default column: the upper flutter boundary).

The numerical functions here work from the matrices (eigenvalues of the 4x4 state
matrix, root finding on the discriminant); the closed forms (S2) are kept apart so
that tests can compare the two. They work in the dimensionless form (M^ = M/(m L^2),
K^ = K/k, loads f, time in units of T = sqrt(m L^2/k)) and convert to SI at the end, so
that a column with m = 1e-300 or k = 1e300 (valid: ``ColumnParams`` checks the ranges in
which the groups and products are finite) gets the same f and Lambda as one with m = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from models.column import ColumnParams, scaled_ratio

STABLE, FLUTTER, DIVERGENCE = "stable", "flutter", "divergence"


#: (mu, kappa, j) of the paper's column: mass ratio B/C, spring ratio B/A, J/(m L^2)
PAPER_COLUMN = (2.0, 1.0, 0.0)


def column_shape(params: ColumnParams) -> tuple[float, float, float]:
    """(mu, kappa, j = J/(m L^2)) of ``params``: the dimensionless shape of the column."""
    return (params.mu, params.kappa, params.j)


def dimensionless_matrices(f: float, gamma: float, col: tuple = PAPER_COLUMN):
    """(M^, K^) with M = m L^2 M^ and K = k K^: the linearization in the groups f = F L/k and
    gamma = m g L/k (Eqs. 34, 37 and the linear part of Eq. 29 divided by m L^2 and k).
    Time in units of T = sqrt(m L^2/k): every function below works on these, so that
    extreme but valid parameters (m = 1e-300, k = 1e300) give the same answer as m = 1.
    ``col`` = (mu, kappa, j) of the general column (Eq. G5 of reference/derivation_general.py):
    M^ = [[mu + 1, 1], [1, 1 + j]], K^ = [[1 + kappa - (mu + 1) gamma - f, -kappa + f],
    [-kappa, kappa - gamma]]; at the paper's (2, 1, 0) exactly the numbers of Eqs. 34, 37."""
    mu, kappa, j = col
    M = np.array([[mu + 1.0, 1.0], [1.0, 1.0 + j]])
    K = np.array([[(1.0 + kappa) - (mu + 1.0) * gamma - f, -kappa + f], [-kappa, kappa - gamma]])
    return M, K


def linear_matrices(params: ColumnParams):
    """(M, K) of the linearization, SI units (Eqs. 34, 37 and the linear part of Eq. 29)."""
    M, K = dimensionless_matrices(params.f, params.gamma, column_shape(params))
    return scaled_ratio((params.m, params.L, params.L), ()) * M, params.k * K


def _dimensionless_state_matrix(f: float, gamma: float, col: tuple = PAPER_COLUMN) -> np.ndarray:
    """A^ of dy/dtau = A^ y, tau = t / T, y = [q1, q2, dq1/dtau, dq2/dtau]."""
    M, K = dimensionless_matrices(f, gamma, col)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -np.linalg.solve(M, K)
    return A


def undamped_state_matrix(params: ColumnParams) -> np.ndarray:
    """A of y' = A y with y = [q1, q2, q1', q2'] (SI: the lower left block is 1/T^2 times the
    dimensionless one)."""
    A = _dimensionless_state_matrix(params.f, params.gamma, column_shape(params))
    A[2:, :2] *= scaled_ratio((params.k,), (params.m, params.L, params.L))
    return A


def _dimensionless_eigenvalues(f: float, gamma: float, col: tuple = PAPER_COLUMN) -> np.ndarray:
    """Eigenvalues sigma = s T of A^, sorted by imaginary then real part."""
    s = np.linalg.eigvals(_dimensionless_state_matrix(f, gamma, col))
    return s[np.lexsort((s.real, s.imag))]


def undamped_eigenvalues(params: ColumnParams) -> np.ndarray:
    """Eigenvalues s of the state matrix (1/s), sorted by imaginary then real part."""
    return _dimensionless_eigenvalues(params.f, params.gamma, column_shape(params)) / params.time_scale


def dimensionless_coefficients(f: float, gamma: float, col: tuple = PAPER_COLUMN):
    """(a2, a1, a0) of det(K^ - Lambda M^) = a2 Lambda^2 + a1 Lambda + a0 (S1),
    Lambda = omega^2 T^2, from the matrices."""
    M, K = dimensionless_matrices(f, gamma, col)
    a2 = np.linalg.det(M)
    a1 = -(K[0, 0] * M[1, 1] + K[1, 1] * M[0, 0] - K[0, 1] * M[1, 0] - K[1, 0] * M[0, 1])
    a0 = np.linalg.det(K)
    return a2, a1, a0


def characteristic_coefficients(params: ColumnParams):
    """(a2, a1, a0) of det(K - lambda M) = a2 lambda^2 + a1 lambda + a0, lambda = omega^2
    (SI: the dimensionless ones times (m L^2)^2, k m L^2 and k^2; these products may
    overflow for extreme columns -- the analysis here uses ``dimensionless_coefficients``)."""
    a2, a1, a0 = dimensionless_coefficients(params.f, params.gamma, column_shape(params))
    mL2 = scaled_ratio((params.m, params.L, params.L), ())
    return a2 * mL2 * mL2, a1 * params.k * mL2, a0 * params.k * params.k


def _discriminant(gamma: float, f: float, col: tuple = PAPER_COLUMN) -> float:
    a2, a1, a0 = dimensionless_coefficients(f, gamma, col)
    return a1 * a1 - 4.0 * a2 * a0


#: the smaller real root at least this fraction of the larger: the signs of the two roots from
#: the stable quadratic formula (each root to a few ulps) are those of ``np.roots``'s (whose
#: error is ~1e-16 of the larger root, 1e-10 of the smaller here); closer to zero, np.roots
#: decides as it always did
_ROOTS_APART = 1e-6


def _classify(f: float, gamma: float, col: tuple = PAPER_COLUMN) -> str:
    a2, a1, a0 = dimensionless_coefficients(f, gamma, col)
    disc = a1 * a1 - 4 * a2 * a0
    if disc < 0:
        return FLUTTER
    q = -0.5 * (a1 + math.copysign(math.sqrt(disc), a1))
    if q != 0.0 and a2 != 0.0:
        r1, r2 = q / a2, a0 / q
        if min(abs(r1), abs(r2)) > _ROOTS_APART * max(abs(r1), abs(r2)):
            return STABLE if r1 > 0 and r2 > 0 else DIVERGENCE
    return _classify_by_roots(a2, a1, a0)


def _classify_by_roots(a2: float, a1: float, a0: float) -> str:
    """STABLE if both roots of a2 L^2 + a1 L + a0 (real: disc >= 0) are positive, by np.roots."""
    lam = np.roots([a2, a1, a0]).real
    return STABLE if np.all(lam > 0) else DIVERGENCE


def undamped_classify(params: ColumnParams) -> str:
    """"stable", "flutter" (complex omega^2) or "divergence" (a real omega^2 <= 0)."""
    return _classify(params.f, params.gamma, column_shape(params))


def _loads_where_quadratic_vanishes(fun) -> list[float]:
    """Roots f >= 0 of ``fun(f)``, a quadratic in the dimensionless load f: fit it exactly
    from three samples, then polish each real root with brentq on ``fun`` itself."""
    fs = np.array([0.0, 1.0, 2.0])
    coeffs = np.polyfit(fs, [fun(f) for f in fs], 2)
    # a fun that is only linear or constant in f (det K) leaves round-off in the leading
    # coefficients, whose spurious roots (~1e16) must not be reported
    coeffs = np.trim_zeros(np.where(np.abs(coeffs) < 1e-9 * np.max(np.abs(coeffs)), 0.0, coeffs), "f")
    roots = []
    for r in np.roots(coeffs):
        if abs(r.imag) > 1e-9 * max(1.0, abs(r.real)) or r.real < -1e-12:
            continue
        f0 = max(r.real, 0.0)
        lo, hi = f0 * (1 - 1e-6) - 1e-12, f0 * (1 + 1e-6) + 1e-12
        if fun(lo) * fun(hi) < 0:
            f0 = brentq(fun, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        roots.append(float(f0))
    return sorted(roots)


def _load_scale(params: ColumnParams) -> float:
    """k / L (N): F = f k / L."""
    return scaled_ratio((params.k,), (params.L,))


def _flutter_boundaries_f(gamma: float, col: tuple = PAPER_COLUMN) -> list[float]:
    return _loads_where_quadratic_vanishes(lambda f: _discriminant(gamma, f, col))


def _divergence_boundaries_f(gamma: float, col: tuple = PAPER_COLUMN) -> list[float]:
    return _loads_where_quadratic_vanishes(lambda f: dimensionless_coefficients(f, gamma, col)[2])


def flutter_boundaries(params: ColumnParams) -> list[float]:
    """Loads F >= 0 (N) where the two squared frequencies coalesce (discriminant of S1 = 0)."""
    return [f * _load_scale(params) for f in _flutter_boundaries_f(params.gamma, column_shape(params))]


def divergence_boundaries(params: ColumnParams) -> list[float]:
    """Loads F >= 0 (N) where a squared frequency is zero (det K(F) = 0, constant term of S1)."""
    return [f * _load_scale(params) for f in _divergence_boundaries_f(params.gamma, column_shape(params))]


def _flutter_f(gamma: float, col: tuple = PAPER_COLUMN) -> float | None:
    for f in _flutter_boundaries_f(gamma, col):
        a2, a1, _ = dimensionless_coefficients(f, gamma, col)
        if -a1 / (2 * a2) > 0:  # coalescence at a positive omega^2: flutter, not divergence
            if f == 0.0 or _classify(max(f * (1 - 1e-7), 0.0), gamma, col) == STABLE:
                return f
    return None


def undamped_flutter_load(params: ColumnParams) -> float | None:
    """Lowest F >= 0 (N) at which the straight column loses stability by flutter (frequency
    coalescence with omega^2 > 0); None if there is none. Numerical, from the (dimensionless)
    matrices: it depends on gamma only, F = f(gamma) k / L."""
    f = _flutter_f(params.gamma, column_shape(params))
    return None if f is None else f * _load_scale(params)


def static_buckling_load(params: ColumnParams) -> float | None:
    """Euler's static criterion: lowest F > 0 (N) at which a squared frequency passes through
    zero (det K(F) = 0) with the column stable just below; None if there is none. For the
    follower load det K grows with F, so this is None for every g >= 0 (Ziegler's paradox:
    the static method finds no critical follower load)."""
    gam, col = params.gamma, column_shape(params)
    for f in _divergence_boundaries_f(gam, col):
        if f > 0 and _classify(f * (1 - 1e-7), gam, col) == STABLE:
            return f * _load_scale(params)
    return None


def divergence_load(params: ColumnParams) -> float | None:
    """Lowest F >= 0 (N) at which the linearized column is in the divergence regime (a real,
    non-oscillatory growing mode), whichever way it gets there: through a zero frequency
    (``static_buckling_load``) or, after the flutter interval, through the second coalescence
    of the squared frequencies onto the negative real axis (upper boundary of S2). 0 if the
    column already diverges at F = 0 (buckling under self-weight); None if never."""
    gam, col = params.gamma, column_shape(params)
    if _classify(0.0, gam, col) == DIVERGENCE:
        return 0.0
    candidates = sorted(set(_flutter_boundaries_f(gam, col)) | set(_divergence_boundaries_f(gam, col)))
    for f in candidates:
        if _classify(f * (1 + 1e-7) + 1e-12, gam, col) == DIVERGENCE:
            return f * _load_scale(params)
    return None


def divergence_load_closed_form(params: ColumnParams) -> float | None:
    """Closed form for a column stable at F = 0 (gamma < (5 - sqrt 13)/6): the upper flutter
    boundary of (S2), F = (k/L) [7/2 - 2 gamma + sqrt((1 - gamma)(2 - gamma))], where the two
    squared frequencies re-coalesce at Lambda = -(gamma + sqrt(...))/2 < 0 (divergence).
    At gamma = 0: (7/2 + sqrt 2) k/L. None outside that range of gamma."""
    if params.general:  # the closed form is the paper's column's
        return None
    gam = params.gamma
    if gam >= (5.0 - math.sqrt(13.0)) / 6.0:
        return None
    return (3.5 - 2.0 * gam + math.sqrt((1.0 - gam) * (2.0 - gam))) * params.k / params.L


def flutter_load_closed_form(params: ColumnParams) -> float | None:
    """Closed form (S2): F = (k/L) [7/2 - 2 gamma - sqrt((1 - gamma)(2 - gamma))], valid for
    gamma < 2/3 (coalescence at positive omega^2); None otherwise."""
    if params.general:  # the closed form is the paper's column's
        return None
    gam = params.gamma
    if gam >= 2.0 / 3.0:
        return None
    f = 3.5 - 2.0 * gam - math.sqrt((1.0 - gam) * (2.0 - gam))
    return f * params.k / params.L if f >= 0 else None


def ziegler_flutter_load(params: ColumnParams) -> float:
    """Ziegler's classical flutter load of the weightless column, (7/2 - sqrt 2) k/L."""
    return (3.5 - math.sqrt(2.0)) * params.k / params.L


@dataclass(frozen=True)
class ModalSummary:
    """Linear modal data at one load: frequencies (rad/s) and growth rates (1/s)."""

    classification: str
    frequencies: tuple[float, ...]
    growth_rates: tuple[float, ...]
    eigenvalues: tuple[complex, ...]


def undamped_modal_summary(params: ColumnParams) -> ModalSummary:
    """Frequencies = Im(s) > 0 of the eigenvalue pairs, growth rates = their Re(s); for
    real eigenvalues (divergence) the frequency is 0 and the growth rate the largest s."""
    # sorted and split in units of 1/T (the thresholds are relative to O(1) eigenvalues),
    # then scaled to 1/s
    sig = _dimensionless_eigenvalues(params.f, params.gamma, column_shape(params))
    T = params.time_scale
    osc = sorted((z for z in sig if z.imag > 1e-12 * max(1.0, abs(z))), key=lambda z: z.imag)
    real = sorted((z.real for z in sig if abs(z.imag) <= 1e-12 * max(1.0, abs(z))), reverse=True)
    freqs = [float(z.imag / T) for z in osc]
    rates = [float(z.real / T) for z in osc]
    if real:
        freqs.append(0.0)
        rates.append(float(real[0] / T))
    return ModalSummary(undamped_classify(params), tuple(freqs), tuple(rates),
                        tuple(complex(z / T) for z in sig))


def natural_frequencies(params: ColumnParams) -> tuple[float, ...]:
    """Linear natural frequencies (rad/s) at the given F, ascending."""
    return undamped_modal_summary(params).frequencies


def undamped_report(params: ColumnParams) -> dict:
    """Everything ``crossval stability`` prints, as plain JSON-able data (SI)."""
    ms = undamped_modal_summary(params)
    bounds = flutter_boundaries(params)
    fl = undamped_flutter_load(params)
    upper = next((F for F in bounds if fl is not None and F > fl), None)
    return {
        "params": params.as_dict(),
        "dimensionless": {"f": params.f, "gamma": params.gamma, "time_scale": params.time_scale},
        "classification": ms.classification,
        "flutter_load": fl,
        "flutter_load_closed_form": flutter_load_closed_form(params),
        "flutter_upper_load": upper,
        "divergence_load": divergence_load(params),
        "divergence_load_closed_form": divergence_load_closed_form(params),
        "static_buckling_load": static_buckling_load(params),
        "ziegler_flutter_load_g0": ziegler_flutter_load(params),
        "frequencies": list(ms.frequencies),
        "growth_rates": list(ms.growth_rates),
        "eigenvalues": [[z.real, z.imag] for z in ms.eigenvalues],
        "units": {"loads": "N", "frequencies": "rad/s", "growth_rates": "1/s"},
    }


def frequency_paths(params: ColumnParams, loads) -> dict[str, np.ndarray]:
    """Im and Re of the eigenvalues s (upper half plane pairs) along a list of loads F (N):
    arrays of shape (len(loads), 2), NaN where a pair does not exist. For plots."""
    loads = np.asarray(loads, dtype=float)
    im = np.full((len(loads), 2), np.nan)
    re = np.full((len(loads), 2), np.nan)
    for i, F in enumerate(loads):
        s = undamped_eigenvalues(params.with_(F=F))
        top = sorted(s, key=lambda z: (-z.imag, z.real))[:2]
        im[i] = sorted(abs(z.imag) for z in top)
        re[i] = sorted(z.real for z in top)
    return {"F": loads, "frequency": im, "growth_rate": re}


def stability_map(params: ColumnParams, f_values, gamma_values) -> np.ndarray:
    """Classification on a (gamma, f) grid: 0 stable, 1 flutter, 2 divergence."""
    code = {STABLE: 0, FLUTTER: 1, DIVERGENCE: 2}
    out = np.zeros((len(gamma_values), len(f_values)), dtype=int)
    cell = lambda gam, f: params.with_(g=gam * params.k / (params.m * params.L),  # noqa: E731
                                       F=f * params.k / params.L)
    fs, gs = np.asarray(f_values, dtype=float), np.asarray(gamma_values, dtype=float)
    if not (fs.size and gs.size and np.isfinite(fs).all() and np.isfinite(gs).all()):
        for i, gam in enumerate(gamma_values):          # every cell validated on its own
            for j, f in enumerate(f_values):
                out[i, j] = code[undamped_classify(cell(gam, f))]
        return out
    # every check of ColumnParams on F and g is an interval (a bound on F, g or a product
    # monotone in each), so the grid's four corners validate every cell; each cell's f and
    # gamma are then the ones its ColumnParams would give (the same F, g and scaled_ratio),
    # without building 10^4 validated copies (the classification is bit-identical)
    for gam in (gs.min(), gs.max()):
        for f in (fs.min(), fs.max()):
            cell(float(gam), float(f))
    col, m, L, k = column_shape(params), params.m, params.L, params.k
    gammas = np.array([scaled_ratio((m, gam * k / (m * L), L), (k,)) for gam in gamma_values])
    f_dimless = np.array([scaled_ratio((f * k / L, L), (k,)) for f in f_values])
    classes = _classify_grid(f_dimless, gammas, col)
    for name, c in code.items():
        out[classes == name] = c
    return out


def _classify_grid(f: np.ndarray, gamma: np.ndarray, col: tuple) -> np.ndarray:
    """``_classify(f[j], gamma[i], col)`` of every cell, shape (len(gamma), len(f)) of class
    names: the same arithmetic on arrays (the same operations in the same order,
    ``np.linalg.det`` of each 2 x 2 as of one: the same bits), np.roots for the cells
    ``_classify`` gives to it."""
    mu, kappa, jr = col
    g2, f2 = np.meshgrid(gamma, f, indexing="ij")
    M = np.array([[mu + 1.0, 1.0], [1.0, 1.0 + jr]])
    K = np.empty(g2.shape + (2, 2))
    K[..., 0, 0] = (1.0 + kappa) - (mu + 1.0) * g2 - f2
    K[..., 0, 1] = -kappa + f2
    K[..., 1, 0] = -kappa
    K[..., 1, 1] = kappa - g2
    a2 = np.linalg.det(M)
    a1 = -(K[..., 0, 0] * M[1, 1] + K[..., 1, 1] * M[0, 0] - K[..., 0, 1] * M[1, 0]
           - K[..., 1, 0] * M[0, 1])
    a0 = np.linalg.det(K)
    disc = a1 * a1 - 4 * a2 * a0
    with np.errstate(invalid="ignore", divide="ignore"):
        q = -0.5 * (a1 + np.copysign(np.sqrt(disc), a1))
        r1, r2 = q / a2, a0 / q
        apart = ((disc >= 0) & (q != 0.0) & (a2 != 0.0)
                 & (np.minimum(abs(r1), abs(r2)) > _ROOTS_APART * np.maximum(abs(r1), abs(r2))))
    out = np.full(g2.shape, FLUTTER, dtype=object)
    out[apart] = np.where((r1 > 0) & (r2 > 0), STABLE, DIVERGENCE)[apart]
    for i, j in zip(*np.nonzero(~apart & ~(disc < 0))):
        out[i, j] = _classify_by_roots(a2, a1[i, j], a0[i, j])
    return out


# -- the one API: any column (N, dampers) -------------------------------------------------------
def state_matrix(params: ColumnParams) -> np.ndarray:
    """A (1/s units), shape (2N, 2N): y = [q1..qN, q1'..qN']."""
    if params.N != 2:
        from reference.continuum import chain
        return chain.state_matrix_si(params)
    if params.damped:
        from reference import damped_stability as ds
        return ds.state_matrix(params, ds.damping_matrix(params))
    return undamped_state_matrix(params)


def eigenvalues(params: ColumnParams) -> np.ndarray:
    """Eigenvalues s (1/s) of ``state_matrix``, sorted by imaginary then real part, (2N,)."""
    if params.N != 2:
        from reference.continuum import chain
        return chain.eigenvalues_si(params)
    if params.damped:
        from reference import damped_stability as ds
        return ds.eigenvalues(params, ds.damping_matrix(params))
    return undamped_eigenvalues(params)


def classify(params: ColumnParams) -> str:
    """"stable", "flutter" (a growing oscillation) or "divergence" (a real growing mode)."""
    if params.N != 2:
        from reference.continuum import chain
        return chain.classify(params)
    if params.damped:
        from reference import damped_stability as ds
        return ds.classify(params, ds.damping_matrix(params))
    return undamped_classify(params)


def flutter_load(params: ColumnParams) -> float | None:
    """Lowest F >= 0 (N) at which the column of ``params`` (its N, its dampers) loses
    stability by flutter from a stable state; None if there is none."""
    if params.N != 2:
        from reference.continuum import chain
        return chain.flutter_load_si(params)
    if params.damped:
        from reference import damped_stability as ds
        return ds.flutter_load_for_damping(params)
    return undamped_flutter_load(params)


def modal_summary(params: ColumnParams) -> ModalSummary:
    """Frequencies (rad/s) = Im s > 0 of the eigenvalue pairs, growth rates (1/s) = their
    Re s, and every eigenvalue, at the given load; a real growing mode adds frequency 0 with
    the largest real s."""
    if params.N != 2:
        s = eigenvalues(params)
        osc = sorted((z for z in s if z.imag > 1e-12 * max(1.0, abs(z))), key=lambda z: z.imag)
        real = sorted((z.real for z in s if abs(z.imag) <= 1e-12 * max(1.0, abs(z))),
                      reverse=True)
        freqs, rates = [float(z.imag) for z in osc], [float(z.real) for z in osc]
        if real:
            freqs.append(0.0)
            rates.append(float(real[0]))
        return ModalSummary(classify(params), tuple(freqs), tuple(rates),
                            tuple(complex(z) for z in s))
    if params.damped:
        from reference import damped_stability as ds
        return ds.modal_summary(params, ds.damping_matrix(params))
    return undamped_modal_summary(params)


def report(params: ColumnParams, damping_limit: float | None = None) -> dict:
    """``crossval stability`` for any column: the two-bar report (``undamped_report`` with the
    damped fields of ``reference.damped_stability`` merged over it) or the chain's; then the
    chain/continuum keys (n_links, load_coefficient, flutter_load_coefficient) and, for a
    damped two-bar column, ``hopf`` (H1-H4 of ``reference.hopf``, exact model;
    ``hopf_models``: l1 of each model) or None."""
    from models.column import ParameterError
    from reference import damped_stability as ds
    if params.N == 2:
        out = undamped_report(params)
        out.update(ds.report_fields(params, damping_limit))
        out.update(hopf_fields(params))
    else:
        if damping_limit is not None:
            raise ParameterError("damping_limit", damping_limit, "is derived for the two-bar "
                                 "column only (N = 2)")
        from reference.continuum import chain
        s = chain.eigenvalues_si(params)
        osc = sorted((z for z in s if z.imag > 1e-12 * max(1.0, abs(z))), key=lambda z: z.imag)
        out = {
            "params": params.as_dict(),
            "dimensionless": {"f": params.f, "gamma": params.gamma, "time_scale": params.time_scale},
            "classification": chain.classify(params),
            "flutter_load": chain.flutter_load_si(params),
            "frequencies": [float(z.imag) for z in osc],
            "growth_rates": [float(z.real) for z in osc],
            "eigenvalues": [[float(z.real), float(z.imag)] for z in s],
            "units": {"loads": "N", "frequencies": "rad/s", "growth_rates": "1/s"},
        }
    fl = out["flutter_load"]
    out["n_links"] = params.N
    out["load_coefficient"] = params.load_coefficient
    out["flutter_load_coefficient"] = None if fl is None else params.with_(F=fl).load_coefficient
    out["units"] = {**out["units"], "load_coefficient": "P L_total^2 / EI, L_total = N L, EI = k L"}
    return out


def hopf_fields(params: ColumnParams) -> dict:
    """{"hopf": ..., "hopf_models": ...} of a damped two-bar column with a flutter load (None
    otherwise: an undamped flutter is a coalescence, not a Hopf point)."""
    from models.column import ParameterError
    from reference import hopf
    if not params.damped or params.N != 2 or flutter_load(params.with_(F=0.0)) is None:
        return {"hopf": None}
    models = ("exact", "consistent") + (() if params.general else ("paper",))
    try:
        points = {m: hopf.hopf_point(params, m) for m in models}
    except ParameterError as exc:     # e.g. no oscillatory critical pair: said, not hidden
        return {"hopf": None, "hopf_note": str(exc)}
    return {"hopf": points["exact"].json_fields(),
            "hopf_models": {m: {"l1": h.l1, "criticality": h.criticality,
                                "amplitude_q2": h.amplitude_q2} for m, h in points.items()}}

