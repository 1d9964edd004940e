"""Monte Carlo case sampling for the backtest (whitepaper "Validation Approach / Scenario").

Each object is run as ``n + 1`` cases:

* case 0 is the nominal case: drag scale ``s_0 = 1`` and flux multiple ``k_0 = 0``;
* cases 1..n are dispersed: ``s_i ~ LogUniform((1 + d)^-1, 1 + d)`` multiplies the product
  ``rho * C_B`` for the whole propagation (multiplicatively symmetric about 1: ``ln s`` is
  uniform on ``[-ln(1 + d), ln(1 + d)]``), and, in the fully predictive scenario only, the
  forecast flux is offset by ``k_i ~ N(0, 1)`` multiples of the forecast's standard
  deviation (``flux_k``; 0 in the other scenarios).

Sampling uses monaco: each variable is a :class:`monaco.InVar` with a scipy distribution
and ``firstcaseismedian=True`` (monaco's own nominal-case mechanism: case 0 is the
distribution median, 1 for the log-uniform and 0 for the normal), drawn with monaco's
percentile sampling (default ``sobol_random``, monaco's default: scrambled Sobol points,
which cover the distribution more evenly than i.i.d. draws for the small n = 20..100 used
here while each draw remains marginally distributed as stated) mapped through the inverse
CDF. The variables get seeds ``base + 1`` and ``base + 2`` and ``ninvar_max = 2``, the
same scheme as :meth:`monaco.Sim.addInVar`. monaco's ``Sim`` itself is not used: its
per-case preprocess/run/postprocess machinery runs one function call per case, whereas the
backtest propagates all cases of an object as one vectorised batch.

Reproducibility: the base seed is ``zlib.crc32`` of ``"norad_id:scenario:seed"``
(:func:`stable_seed`; not Python's per-process salted ``hash``), so the draws depend only
on the object, the scenario, n, the sample method and the optional user seed. The
percentiles do not depend on ``d``: a dispersion sweep uses common random numbers
(the same percentiles mapped through each ``d``), which makes the sweep curves smooth.
``d = 0`` gives all scales exactly 1.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
import scipy.stats

from leonid_core.backtest.scenarios import (  # noqa: F401 - re-exported: the auto d table lives with the scenarios
    AUTO_DISPERSION,
    SCENARIOS,
    auto_dispersion,
)

#: monaco sample methods accepted here (monaco.SampleMethod values)
SAMPLE_METHODS = ("random", "sobol_random", "halton_random", "latin_hypercube")
DEFAULT_SAMPLE_METHOD = "sobol_random"


def stable_seed(*parts) -> int:
    """Deterministic 32-bit seed from the given parts (``zlib.crc32`` of ``":".join(map(str, parts))``).

    Identical across processes and machines, unlike the built-in ``hash``.
    """
    if not parts:
        raise ValueError("stable_seed needs at least one part")
    return zlib.crc32(":".join(str(p) for p in parts).encode("utf-8")) & 0xFFFFFFFF


def case_seed(norad_id: int, scenario: str, seed: int | None = None) -> int:
    """Base seed of the dispersion draws for one (object, scenario) pair (see module doc)."""
    return stable_seed(int(norad_id), str(scenario), 0 if seed is None else int(seed))


@dataclass(frozen=True)
class DispersedCases:
    """The n + 1 cases of one object. ``scale`` (n+1,) multiplies rho * C_B [-]; ``flux_k``
    (n+1,) is the forecast-flux offset in forecast standard deviations [-]; case 0 is nominal.
    ``seed`` is the base seed used, ``dispersion`` the d used, ``sample_method`` monaco's method."""

    scale: np.ndarray
    flux_k: np.ndarray
    seed: int
    dispersion: float
    sample_method: str

    @property
    def n_cases(self) -> int:
        return int(self.scale.size)


def _draw(name: str, n: int, dist, distkwargs: dict, ninvar: int, seed: int, method: str) -> np.ndarray:
    """n + 1 values (case 0 = distribution median) of one monaco InVar."""
    import monaco as mc  # local: monaco pulls in plotting/dask machinery at import

    var = mc.InVar(
        name,
        ndraws=n,
        dist=dist,
        distkwargs=distkwargs,
        samplemethod=mc.SampleMethod(method),
        ninvar=ninvar,
        seed=seed % 2**32,
        firstcaseismedian=True,
        autodraw=False,
    )
    var.draw(ninvar_max=2)
    return np.asarray(var.nums, dtype=float)


def sample_cases(
    norad_id: int,
    scenario: str,
    n_dispersed: int,
    dispersion: float,
    *,
    seed: int | None = None,
    sample_method: str = DEFAULT_SAMPLE_METHOD,
    disperse_flux: bool | None = None,
) -> DispersedCases:
    """Draw the nominal case plus ``n_dispersed`` cases for one object and scenario.

    ``dispersion`` is d as a fraction (0.08 for 8 %), d >= 0. ``disperse_flux`` defaults to
    ``scenario == 'predictive'``. Raises ValueError for an unknown scenario or method,
    negative n or d.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")
    if sample_method not in SAMPLE_METHODS:
        raise ValueError(f"unknown sample method {sample_method!r}; expected one of {SAMPLE_METHODS}")
    if int(n_dispersed) != n_dispersed or n_dispersed < 0:
        raise ValueError(f"n_dispersed must be a non-negative integer, got {n_dispersed!r}")
    n = int(n_dispersed)
    d = float(dispersion)
    if not np.isfinite(d) or d < 0:
        raise ValueError(f"dispersion must be a finite fraction >= 0 (0.08 = 8 %), got {dispersion!r}")
    if disperse_flux is None:
        disperse_flux = scenario == "predictive"
    base = case_seed(norad_id, scenario, seed)

    if n == 0:
        return DispersedCases(np.ones(1), np.zeros(1), base, d, sample_method)
    if d == 0.0:
        scale = np.ones(n + 1)
    else:
        scale = _draw("drag_scale", n, scipy.stats.loguniform, {"a": 1.0 / (1.0 + d), "b": 1.0 + d}, 1, base + 1, sample_method)
        scale[0] = 1.0  # the median sqrt(a*b) = 1 up to rounding; the nominal case is exactly 1
    if disperse_flux:
        flux_k = _draw("flux_k", n, scipy.stats.norm, {"loc": 0.0, "scale": 1.0}, 2, base + 2, sample_method)
        flux_k[0] = 0.0
    else:
        flux_k = np.zeros(n + 1)
    return DispersedCases(scale=scale, flux_k=flux_k, seed=base, dispersion=d, sample_method=sample_method)
