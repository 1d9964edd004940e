"""The response-fraction density correction: the real thermosphere responds to the 81-day mean
flux with a fraction ``1 - kappa`` of NRLMSISE-00's OWN response at the object's altitude.

Why
---
The C_B estimated from TLEs is an effective C_B relative to the density model, so a model error
that changes with solar activity makes the C_B drift between the lookback window and the
prediction year (``bench/accuracy/README.md``: the 30-day C_B is a median 5 % above the final
year's on the 90 shared objects, and ln(ratio) follows the change of F81 between window and
year). :mod:`leonid_core.drag.solar_correction` models that with one power law in F81 for all
altitudes. Physically the error sits in the model's exospheric temperature: if NRLMSISE-00's
temperature rises too steeply with F81 for the epoch (F10.7 is an imperfect EUV proxy), its
density error at a fixed altitude is a fraction of its own density response to the same change,
and that response grows with altitude (the density's sensitivity to temperature is the
scale-height effect: d ln rho / d ln F81 of NRLMSISE-00 is about 1.4 at 300 km, 2.2 at 450 km
and 2.8 at 600 km). So::

    ln(rho_eff / rho_NRLMSISE-00) = -kappa * S(h, F81),
    S(h, F) = ln rho_bar(h, F) - ln rho_bar(h, F_ref)

``rho_bar(h, F)`` is NRLMSISE-00's mean density at altitude ``h`` over latitude (-75..75 deg,
7 values), longitude / local time (8 values at a fixed UT) and four mid-season days, with daily
F10.7 = 81-day mean = F and Ap 15 (:func:`response_table`, computed once per process from the
model itself on a 50 km x 20 sfu grid, bilinear in between). ``kappa = 0`` is the seed method
exactly; ``kappa`` is one population parameter (:data:`DEFAULT_KAPPA`).

Applied consistently, as the power law: in the instantaneous C_B of every TLE pair (the pair's
density and drag torque times the pair's time-mean factor, along the altitude linear between
the pair's two mean SMAs: :meth:`ResponseDensityCorrection.pair_factor` through
:func:`leonid_core.drag.solar_correction.corrected_pairs`) and in propagation (the propagator's
``density_factor`` hook; ``uses_altitude`` asks it for the state's mean SMA altitude
``a - R_E`` [km]). F81 is the 81-day mean F10.7 NRLMSISE-00 itself receives: observed in the
perfect and historical scenarios, the solar-cycle forecast in the predictive one, and in the
predictive C_B window the drivers as known at the start
(:mod:`leonid_core.spaceweather.known_at_start`), so the correction is as causal as the model.
``F_ref`` only rescales the reported C_B (it cancels between estimation and propagation).

Range of validity
-----------------
``kappa`` was fitted (:mod:`leonid_core.drag.correction_fit`, ``bench/accuracy/``) on the shared
objects: mean SMA altitude 300-590 km, 2022-11 .. 2025-02 (solar cycle 25 rise and maximum),
F81 130-225 sfu. F81 is clipped to [:data:`F_MIN_SFU`, :data:`F_MAX_SFU`] and the altitude to
[:data:`ALT_MIN_KM`, :data:`ALT_MAX_KM`], so the correction is never extrapolated beyond the
activity it was fitted on (below 130 sfu the factor is that of 130 sfu). The altitude is the
mean SMA altitude, not the perigee's: right for the near-circular orbits it was fitted on; for
eccentric orbits the drag comes from near perigee, where the response is weaker. It models the
F81 response only, not storms (Ap showed no effect), seasons (not identifiable by time from one
year of starts) or other eras.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: altitude grid of the response table [km] (mean SMA altitude; clipped to its ends)
ALT_GRID_KM = np.arange(250.0, 701.0, 50.0)
ALT_MIN_KM, ALT_MAX_KM = float(ALT_GRID_KM[0]), float(ALT_GRID_KM[-1])
#: 81-day mean F10.7 nodes of the response table [sfu], spanning the fitted range (clipped to its ends)
F_GRID_SFU = np.array([130.0, 150.0, 170.0, 190.0, 210.0, 225.0])
F_MIN_SFU, F_MAX_SFU = float(F_GRID_SFU[0]), float(F_GRID_SFU[-1])
#: reference 81-day mean F10.7 [sfu]: S(h, F_ref) = 0, the corrected C_B equals the seed's there
F_REF_SFU = 150.0
#: the fraction of NRLMSISE-00's F81 response that the real thermosphere did not show: least
#: squares of ln(C_B 30 d / C_B year) on the window-minus-year mean of -S over all 90 backtested
#: shared objects (0.466; bench/accuracy/response_table2.py fit: 5-fold by object 0.44-0.49, by time 0.37)
DEFAULT_KAPPA = 0.47
#: Ap of the response table (quiet-to-moderate; the response to F81 hardly depends on it)
_TABLE_AP = 15.0
#: the table's mean: latitudes [deg], longitudes [deg] (at a fixed UT they sweep local time) and
#: the four mid-season days of 2000 [UTC MJD]; 1 344 points per node, 80,640 model calls in all
#: (0.4 s once per process; a 9 x 12 x 4 mean moves S by at most 0.005 of its 1.27)
_TABLE_LAT_DEG = np.linspace(-75.0, 75.0, 7)
_TABLE_LON_DEG = np.arange(0.0, 360.0, 45.0)
_TABLE_DAYS_MJD = 51544.5 + 365.25 * (np.arange(4) + 0.5) / 4.0
#: samples per day of a TLE pair's mean factor (F81 is an 81-day mean: 4 a day resolve it)
_PAIR_SAMPLES_PER_DAY = 4.0


@lru_cache(maxsize=1)
def response_table() -> np.ndarray:
    """S(h, F) [natural log] on ``ALT_GRID_KM x F_GRID_SFU`` from NRLMSISE-00 (module docstring);
    read-only, computed once per process."""
    from leonid_core.dynamics.atmosphere import density_kg_m3
    from leonid_core.spaceweather.source import MsisInputs

    t, la, lo, h, ff = np.meshgrid(_TABLE_DAYS_MJD, _TABLE_LAT_DEG, _TABLE_LON_DEG, ALT_GRID_KM, F_GRID_SFU,
                                   indexing="ij")
    rho = density_kg_m3(t, la, lo, h, MsisInputs(f107=ff, f107a=ff, ap=np.full(ff.shape + (7,), _TABLE_AP)))
    ln = np.log(np.asarray(rho, float).mean(axis=(0, 1, 2)))  # (alt, F)
    out = ln - ln[:, list(F_GRID_SFU).index(F_REF_SFU)][:, None]
    out.setflags(write=False)
    return out


def response_term(f107a_sfu, alt_km) -> np.ndarray:
    """``-S(h, F81)`` [natural log] (broadcast; bilinear on the table, F81 and h clipped to it)."""
    tab = response_table()
    f, h = np.broadcast_arrays(np.asarray(f107a_sfu, float), np.asarray(alt_km, float))
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(h))):
        raise ValueError("density response correction: non-finite 81-day mean F10.7 or altitude")
    fc, hc = np.clip(f, F_MIN_SFU, F_MAX_SFU), np.clip(h, ALT_MIN_KM, ALT_MAX_KM)
    i = np.clip(np.searchsorted(F_GRID_SFU, fc, side="right") - 1, 0, F_GRID_SFU.size - 2)
    k = np.clip(np.searchsorted(ALT_GRID_KM, hc, side="right") - 1, 0, ALT_GRID_KM.size - 2)
    u = (fc - F_GRID_SFU[i]) / (F_GRID_SFU[i + 1] - F_GRID_SFU[i])
    w = (hc - ALT_GRID_KM[k]) / (ALT_GRID_KM[k + 1] - ALT_GRID_KM[k])
    s = (1 - w) * ((1 - u) * tab[k, i] + u * tab[k, i + 1]) + w * ((1 - u) * tab[k + 1, i] + u * tab[k + 1, i + 1])
    return -s


@dataclass(frozen=True)
class ResponseDensityCorrection:
    """``rho_eff = rho_NRLMSISE-00 * exp(-kappa S(h, F81))`` (module docstring); ``kappa`` [-]
    in [0, 1) (1 would remove the model's whole F81 response)."""

    kappa: float = DEFAULT_KAPPA
    #: the propagator passes the state's mean SMA altitude [km] to the hook
    uses_altitude = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.kappa) and 0.0 <= self.kappa < 1.0):
            raise ValueError(f"response correction: kappa must be in [0, 1), got {self.kappa}")

    @property
    def label(self) -> str:
        return (f"rho x exp(-{self.kappa:.3g} S(h, F81)): the fraction {1 - self.kappa:.3g} of NRLMSISE-00's own "
                f"F81 response at the mean SMA altitude, F81 clipped to [{F_MIN_SFU:g}, {F_MAX_SFU:g}] sfu")

    def factor(self, t_mjd, f107a_sfu, alt_km) -> np.ndarray:
        """Density multiplier for 81-day mean F10.7 [sfu] at mean SMA altitude [km] (broadcast;
        ``t_mjd`` is accepted for the hook's signature and not used)."""
        return np.exp(self.kappa * response_term(f107a_sfu, alt_km))

    def __call__(self, t_mjd, drivers, alt_km) -> np.ndarray:
        """The propagator's ``density_factor`` hook: (times, MsisInputs, mean SMA altitude [km])."""
        return self.factor(t_mjd, drivers.f107a, alt_km)

    def pair_factor(self, t1_mjd, t2_mjd, space_weather, alt1_km, alt2_km) -> np.ndarray:
        """Mean multiplier over each TLE pair [t1, t2] (UTC MJD), sampled uniformly in time like
        the pair's density (4 a day, trapezoid), the altitude linear from ``alt1`` to ``alt2``."""
        t1, t2 = np.asarray(t1_mjd, float), np.asarray(t2_mjd, float)
        if t1.size == 0:
            return np.zeros(0)
        h1, h2 = np.asarray(alt1_km, float), np.asarray(alt2_km, float)
        size = np.maximum(2, np.ceil((t2 - t1) * _PAIR_SAMPLES_PER_DAY).astype(np.int64) + 1)
        pair = np.repeat(np.arange(t1.size), size)
        node = np.arange(pair.size) - np.repeat(np.cumsum(size) - size, size)
        last = np.repeat(size - 1, size)
        frac = node / last
        t = t1[pair] + frac * (t2 - t1)[pair]
        h = h1[pair] + frac * (h2 - h1)[pair]
        w = np.where((node == 0) | (node == last), 0.5, 1.0) / last
        fac = self.factor(t, space_weather.msis_inputs(t).f107a, h)
        return np.bincount(pair, weights=fac * w, minlength=t1.size)
