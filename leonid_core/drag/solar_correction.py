"""Solar-activity density correction: the ``solar-corrected`` C_B method.

Why
---
C_B estimated from TLEs is an *effective* C_B relative to the density model: it absorbs any
density-model bias. A constant bias cancels (the same model estimates C_B and propagates), a
bias that changes with the atmosphere's state does not. On the 90 backtested shared objects
(``bench/accuracy/README.md``) the C_B from the 30 days before the start is a median 5 %
higher than the C_B of the following year (10-90 %: 0.83-1.28), and the log ratio
correlates with the change of the 81-day mean F10.7 between the window and the year
(r = +0.48 for F81, +0.56 for daily F10.7; the held-out set: +0.59): NRLMSISE-00's density
rises faster with F10.7 than the real thermosphere did in 2022-2025, so a C_B fitted in a
quieter window predicts too much drag in a more active year and the predictions come down
too early (the historical scenario's negative median error).

Physically: at fixed altitude the model density depends on the exospheric temperature,
which NRLMSISE-00 drives with F10.7 (81-day mean and daily) as the EUV proxy. If the model's
temperature (hence scale-height) response to F10.7 is too steep for the epoch -- F10.7 is
an imperfect EUV proxy and its relation to the EUV that heats the thermosphere differs
between cycles; density-model validations against orbit-derived densities report MSIS-class
biases that depend on solar activity -- the ratio of true to model density falls as a
smooth function of F81, locally a power law. The correction models that and applies it
CONSISTENTLY:

    rho_eff = rho_NRLMSISE-00 * f,   ln f = -beta ln(F81 / F_ref)  [+ optional seasonal terms]

in the instantaneous C_B of every TLE pair (the pair's density and drag torque are multiplied
by the pair's time-mean factor, :func:`corrected_pairs`) and in propagation (the
propagator's ``density_factor`` hook multiplies the density of every stage). ``F81`` is the
81-day mean F10.7 NRLMSISE-00 itself receives (``MsisInputs.f107a``), so one input drives
the model and its correction: observed in the perfect and historical scenarios, the
solar-cycle forecast in the predictive one. ``F_ref`` only rescales the reported C_B (it
cancels between estimation and propagation): the corrected C_B equals the NRLMSISE-00 C_B
at F81 = F_ref.

The seasonal terms (annual and semiannual harmonics of ln f, the other density-model error
the analysis finds: r = +0.56 with the window's annual phase) are supported but OFF by
default: with them the fit improves in sample and 5-fold by object, but by time (train on
objects that decayed before a date) the five coefficients are not identifiable from one
year of starts and the out-of-sample ratios get worse (``bench/accuracy/README.md``).

``beta`` is a population parameter, not per object: :data:`DEFAULT_BETA` = 0.88 is the
least-squares fit (:mod:`leonid_core.drag.correction_fit`) on all 90 backtested shared
objects of ln(C_B 30 d / C_B year) against the window-minus-year mean of ln F81
(``bench/accuracy/fit_correction.py``; 5-fold by object it gives 0.81-0.93, by time
0.25-0.67 on the 29-60 earliest-decaying objects). beta = 0 is the seed method exactly.

Range of validity
-----------------
Fitted on objects at 400-590 km mean altitude at the start (descending to 300 km), 2022-11
to 2025-02 (solar cycle 25 rise and maximum), F81 between 130 and 225 sfu. F81 is clipped to
[:data:`F_BAR_MIN_SFU`, :data:`F_BAR_MAX_SFU`] so the power law is never extrapolated beyond
the activity range it was fitted on (below 130 sfu the factor is that of 130 sfu). It is a
population correction of the F10.7 response; it does not model altitude-dependent biases,
storms (Ap: r = -0.03), or a secular density trend (a constant bias cancels in C_B anyway).
Other eras (solar minimum, cycles with another F10.7-EUV relation) are outside what the
fit can show.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from leonid_core.constants import R_EARTH_KM
from leonid_core.drag.response_correction import DEFAULT_KAPPA, ResponseDensityCorrection

CB_METHOD_SEED = "seed"
CB_METHOD_SOLAR = "solar-corrected"
#: the response-fraction form of the solar-activity correction (leonid_core.drag.response_correction):
#: selectable, not the default (measured through Table 2 in bench/accuracy/README.md)
CB_METHOD_RESPONSE = "response-corrected"
CB_METHODS = (CB_METHOD_SEED, CB_METHOD_SOLAR, CB_METHOD_RESPONSE)
DEFAULT_CB_METHOD = CB_METHOD_SOLAR
#: reference 81-day mean F10.7 [sfu]: the corrected C_B equals the NRLMSISE-00 one here
F_REF_SFU = 150.0
#: F-bar range the correction was fitted on [sfu]; F-bar is clipped to it
F_BAR_MIN_SFU = 130.0
F_BAR_MAX_SFU = 225.0
#: exponent of the density correction (fitted, see module docstring and bench/accuracy/)
DEFAULT_BETA = 0.88
#: one line per C_B method (CLI help, table2.md), with the default coefficients
CB_METHOD_HELP = {
    CB_METHOD_SEED: "the whitepaper's method, NRLMSISE-00 alone",
    CB_METHOD_SOLAR: (f"NRLMSISE-00 x (F81 / {F_REF_SFU:g} sfu)^-{DEFAULT_BETA:g}, the F81 power law of "
                      "leonid_core.drag.solar_correction"),
    CB_METHOD_RESPONSE: (f"NRLMSISE-00 x exp(-{DEFAULT_KAPPA:g} S(h, F81)), the fraction {1 - DEFAULT_KAPPA:.2g} of "
                         "NRLMSISE-00's own F81 response at the mean SMA altitude "
                         "(leonid_core.drag.response_correction)"),
}
#: (a1, b1, a2, b2): annual and semiannual log-density terms (off by default, see above)
DEFAULT_SEASONAL = (0.0, 0.0, 0.0, 0.0)
_MJD_J2000 = 51544.5
_YEAR_DAYS = 365.25
#: samples per day used for a TLE pair's mean correction factor (F-bar is an 81-day mean)
_PAIR_SAMPLES_PER_DAY = 4.0


@dataclass(frozen=True)
class SolarDensityCorrection:
    """``rho_eff = rho_model * f``, ``ln f = -beta ln(F81 / F_ref) + a1 cos(w d) + b1 sin(w d)
    + a2 cos(2 w d) + b2 sin(2 w d)`` (module docstring); ``F81`` clipped to
    [``f_min_sfu``, ``f_max_sfu``], ``d`` days since J2000 (the phase of the year), ``w = 2 pi /
    365.25 d``. ``beta`` [-]; ``annual_*``, ``semiannual_*`` [-, natural log]; F in sfu.
    """

    beta: float = DEFAULT_BETA
    annual_cos: float = DEFAULT_SEASONAL[0]
    annual_sin: float = DEFAULT_SEASONAL[1]
    semiannual_cos: float = DEFAULT_SEASONAL[2]
    semiannual_sin: float = DEFAULT_SEASONAL[3]
    f_ref_sfu: float = F_REF_SFU
    f_min_sfu: float = F_BAR_MIN_SFU
    f_max_sfu: float = F_BAR_MAX_SFU

    def __post_init__(self) -> None:
        if not all(np.isfinite(v) and abs(v) <= 3.0 for v in self.coefficients):
            raise ValueError(f"density-correction coefficients must be finite and <= 3 in size, got {self.coefficients}")
        if not (0.0 < self.f_min_sfu <= self.f_ref_sfu <= self.f_max_sfu):
            raise ValueError(f"need 0 < f_min <= f_ref <= f_max, got {self.f_min_sfu}, {self.f_ref_sfu}, "
                             f"{self.f_max_sfu} sfu")

    @classmethod
    def from_coefficients(cls, theta, **kw) -> SolarDensityCorrection:
        """From ``(beta, a1, b1, a2, b2)`` (the order of :func:`design_terms`)."""
        b, a1, b1, a2, b2 = (float(v) for v in theta)
        return cls(beta=b, annual_cos=a1, annual_sin=b1, semiannual_cos=a2, semiannual_sin=b2, **kw)

    @property
    def coefficients(self) -> tuple[float, float, float, float, float]:
        return (self.beta, self.annual_cos, self.annual_sin, self.semiannual_cos, self.semiannual_sin)

    @property
    def label(self) -> str:
        b, a1, b1, a2, b2 = self.coefficients
        return (f"rho x (F81/{self.f_ref_sfu:g})^-{b:.3g} x exp({a1:+.3f} cos wd {b1:+.3f} sin wd "
                f"{a2:+.3f} cos 2wd {b2:+.3f} sin 2wd), F81 clipped to [{self.f_min_sfu:g}, {self.f_max_sfu:g}] sfu")

    def log_factor(self, t_mjd, f107a_sfu) -> np.ndarray:
        """ln of the density multiplier at UTC MJD ``t_mjd`` for 81-day mean F10.7 [sfu].

        Without seasonal terms (the default: all four zero) only the F81 term is formed, the
        same number as the dot product with the full design (the zero terms add exact zeros;
        tested bit for bit): the propagator calls this twice per step, and the four harmonics
        were most of the call's cost."""
        if not any(self.coefficients[1:]):
            f = np.asarray(f107a_sfu, dtype=float)
            if not np.all(np.isfinite(f)):
                raise ValueError("density correction: non-finite 81-day mean F10.7 in the drivers")
            f, _ = np.broadcast_arrays(f, np.asarray(t_mjd, dtype=float))
            return -np.log(np.clip(f, self.f_min_sfu, self.f_max_sfu) / self.f_ref_sfu) * self.beta
        return design_terms(t_mjd, f107a_sfu, self) @ np.asarray(self.coefficients)

    def factor(self, t_mjd, f107a_sfu) -> np.ndarray:
        """Density multiplier at UTC MJD ``t_mjd`` (broadcast) for 81-day mean F10.7 [sfu]."""
        return np.exp(self.log_factor(t_mjd, f107a_sfu))

    def __call__(self, t_mjd, drivers) -> np.ndarray:
        """The propagator's ``density_factor`` hook: (times, MsisInputs) -> multiplier."""
        return self.factor(t_mjd, drivers.f107a)

    def pair_factor(self, t1_mjd, t2_mjd, space_weather) -> np.ndarray:
        """Mean density multiplier over each TLE pair [t1, t2] (UTC MJD), sampled uniformly in
        time like the pair's density (F81 is an 81-day mean, so 4 samples a day resolve it)."""
        t1 = np.asarray(t1_mjd, float)
        t2 = np.asarray(t2_mjd, float)
        if t1.size == 0:
            return np.zeros(0)
        # each pair its own uniform grid, 4 nodes a day (ragged, flattened: one driver lookup)
        size = np.maximum(2, np.ceil((t2 - t1) * _PAIR_SAMPLES_PER_DAY).astype(np.int64) + 1)
        pair = np.repeat(np.arange(t1.size), size)
        node = np.arange(pair.size) - np.repeat(np.cumsum(size) - size, size)
        last = np.repeat(size - 1, size)
        t = t1[pair] + (node / last) * (t2 - t1)[pair]
        w = np.where((node == 0) | (node == last), 0.5, 1.0) / last  # trapezoid mean
        fac = self.factor(t, space_weather.msis_inputs(t).f107a)
        return np.bincount(pair, weights=fac * w, minlength=t1.size)


def design_terms(t_mjd, f107a_sfu, limits: SolarDensityCorrection | None = None) -> np.ndarray:
    """The correction's terms ``(-ln(F81/F_ref), cos wd, sin wd, cos 2wd, sin 2wd)`` along a
    last axis of 5 (``ln f`` is their dot product with the coefficients)."""
    lim = limits or SolarDensityCorrection()
    f = np.asarray(f107a_sfu, dtype=float)
    if not np.all(np.isfinite(f)):
        raise ValueError("density correction: non-finite 81-day mean F10.7 in the drivers")
    t = np.asarray(t_mjd, dtype=float)
    f, t = np.broadcast_arrays(f, t)
    ph = 2.0 * np.pi * (t - _MJD_J2000) / _YEAR_DAYS
    return np.stack((-np.log(np.clip(f, lim.f_min_sfu, lim.f_max_sfu) / lim.f_ref_sfu),
                     np.cos(ph), np.sin(ph), np.cos(2 * ph), np.sin(2 * ph)), axis=-1)


def correction_for(method: str, coefficients=None):
    """The density correction a C_B method uses: None for ``seed``, the F81 power law
    (:class:`SolarDensityCorrection`) for ``solar-corrected``, the response fraction
    (:class:`~leonid_core.drag.response_correction.ResponseDensityCorrection`) for
    ``response-corrected``, each with its fitted defaults. ``coefficients`` override them
    (out-of-sample studies fit them on training objects): ``(beta, a1, b1, a2, b2)`` for the power
    law, ``kappa`` for the response form, or a correction object of the method's class (used as it is)."""
    if method == CB_METHOD_SEED:
        return None
    kinds = {CB_METHOD_SOLAR: SolarDensityCorrection, CB_METHOD_RESPONSE: ResponseDensityCorrection}
    if method not in kinds:
        raise ValueError(f"unknown C_B method {method!r}; expected one of {', '.join(CB_METHODS)}")
    kind = kinds[method]
    if isinstance(coefficients, (SolarDensityCorrection, ResponseDensityCorrection)):
        if not isinstance(coefficients, kind):
            raise ValueError(f"C_B method {method!r} takes a {kind.__name__}, got a {type(coefficients).__name__}")
        return coefficients
    if coefficients is None:
        return kind()
    if kind is SolarDensityCorrection:
        return SolarDensityCorrection.from_coefficients(coefficients)
    return ResponseDensityCorrection(float(coefficients))


def corrected_pairs(inst, correction, space_weather):
    """InstantaneousCb with every computed pair re-expressed against the corrected density
    (``correction``: :class:`SolarDensityCorrection` or
    :class:`~leonid_core.drag.response_correction.ResponseDensityCorrection`, which also gets
    the pair's two mean SMA altitudes): density and drag-torque means times the pair's mean
    factor, the pair C_B values divided by it (``dh`` is the observation and stays). The result
    feeds :func:`leonid_core.drag.filtering.estimate_cb` unchanged. Adds ``density_factor``."""
    pairs = inst.pairs.copy()
    ok = (pairs["reject_reason"] == "").to_numpy() & np.isfinite(pairs["torque_mean_kg_s2"].to_numpy())
    fac = np.full(len(pairs), np.nan)
    if ok.any():
        args = (pairs["t1_mjd"].to_numpy()[ok], pairs["t2_mjd"].to_numpy()[ok], space_weather)
        if getattr(correction, "uses_altitude", False):
            args += (pairs["a1_km"].to_numpy()[ok] - R_EARTH_KM, pairs["a2_km"].to_numpy()[ok] - R_EARTH_KM)
        fac[ok] = correction.pair_factor(*args)
    pairs["density_factor"] = fac
    f = np.where(ok, fac, 1.0)
    for col in ("rho_mean_kg_m3", "torque_mean_kg_s2"):
        pairs[col] = pairs[col].to_numpy() * f
    for col in ("cb_m2_per_kg", "cb_whitepaper_m2_per_kg"):
        pairs[col] = pairs[col].to_numpy() / f
    return replace(inst, pairs=pairs)
