"""The ``[hopf_maps]`` and ``[lyapunov]`` suite studies (``crossval.studies.registry``).

``[hopf_maps]``: the first Lyapunov coefficient over the general column's planes
(``crossval.hopf_study``: (mu, j) and (kappa, beta) at a few gamma), result ``HopfMaps``.
``[lyapunov]``: the largest Lyapunov exponent of the undamped column over loads F / F_fl
(``crossval.lyapunov_study``), the column the suite's params (its g), result ``LyapunovStudy``.

Suite tables (every key optional)::

    [hopf_maps]
    n = 50                         # cells per axis (>= 2)
    gammas = [0.0, 0.0981, 0.2]    # self-weight levels gamma = m g L / k
    planes = ["mu_j", "kappa_beta"]
    zeta = 0.1                     # joint damping zeta1 (= zeta2 on mu_j, zeta2 = beta zeta1)

    [lyapunov]
    load_ratios = [1.0, 1.05, 1.1, 1.2]
    models = ["exact", "consistent", "paper"]
    a0 = 0.01                      # start q = (a0, a0) rad at rest
    t_end = 1000.0                 # s
    renorm = 1.0                   # s between renormalizations
"""

from __future__ import annotations

from dataclasses import dataclass

from crossval.hopf_study import GAMMAS, PLANES, ZETA, HopfMaps, run_maps
from crossval.lyapunov_study import LyapunovConfig, LyapunovStudy
from models.column import ColumnParams, ParameterError, check_real


@dataclass(frozen=True)
class HopfMapsConfig:
    n: int = 50
    gammas: tuple = GAMMAS
    planes: tuple = tuple(PLANES)
    zeta: float = ZETA

    def __post_init__(self):
        if not isinstance(self.n, int) or isinstance(self.n, bool) or not 2 <= self.n <= 400:
            raise ParameterError("n", self.n, "must be an integer in 2 .. 400 (cells per axis)")
        if not isinstance(self.gammas, (list, tuple)) or not self.gammas:
            raise ParameterError("gammas", self.gammas, "must be a non-empty list of numbers >= 0")
        object.__setattr__(self, "gammas", tuple(check_real("gammas", g, lower=0.0, strict=False,
                                                            upper=1.0) for g in self.gammas))
        if (not isinstance(self.planes, (list, tuple)) or not self.planes
                or any(p not in PLANES for p in self.planes)):
            raise ParameterError("planes", self.planes, f"must be a list of {', '.join(PLANES)}")
        object.__setattr__(self, "planes", tuple(self.planes))
        object.__setattr__(self, "zeta", check_real("zeta", self.zeta, lower=0.0, upper=1e3))


def run_hopf_maps(params: ColumnParams, config: HopfMapsConfig) -> HopfMaps:
    """The maps are dimensionless (unit column m = L = k = 1): ``params`` is not used."""
    from crossval import progress
    with progress.steps(config.n * len(config.gammas) * len(config.planes), "row") as step:
        return run_maps(config.n, config.gammas, config.planes, config.zeta,
                        progress=lambda i, n: step())


def run_lyapunov_study(params: ColumnParams, config: LyapunovConfig) -> LyapunovStudy:
    """The study on the suite's column (its g): loads as ratios of its undamped F_fl."""
    from crossval.lyapunov_study import run_lyapunov
    if params.damped or params.N != 2:
        raise ParameterError("params", params.as_dict(), "the Lyapunov study is for the "
                             "undamped two-bar column (c1 = c2 = 0, N = 2)")
    return run_lyapunov(LyapunovConfig(**{**config.as_dict(), "g": params.g}), base=params)


__all__ = ["HopfMapsConfig", "run_hopf_maps", "run_lyapunov_study", "HopfMaps",
           "LyapunovConfig", "LyapunovStudy"]
