"""Operational use: the deorbit-date distribution of an object flying at a given date.

latest element set at or before ``at`` -> C_B from the element sets in the lookback window
ending at ``at`` (causal; all data when ``lookback_days`` is None) -> the MSFC forecast issue
published by ``at`` joined to the observations up to ``at`` -> ``n`` dispersed cases (drag
scale and flux multiple, as the predictive backtest) -> the distribution of the epoch the
mean SMA altitude falls below 300 km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from leonid_core.backtest.cb_source import catalog_cb_estimate
from leonid_core.backtest.predict import mean_elements_from_row
from leonid_core.drag.estimation import instantaneous_cb
from leonid_core.drag.filtering import estimate_cb
from leonid_core.backtest.dispersion import sample_cases
from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate
from leonid_core.timeutil import mjd_to_iso

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


class ForecastNotPossible(ValueError):
    """The object cannot be forecast at that date (reason in the message)."""


@dataclass
class LifetimeForecast:
    norad_id: int
    at_mjd: float
    epoch_mjd: float  # element set used
    cb_m2_per_kg: float
    cb_sigma_m2_per_kg: float
    deorbit_mjd: np.ndarray  # (n_cases,), NaN = beyond max_days
    scale: np.ndarray
    flux_k: np.ndarray
    space_weather: str
    max_days: float
    cb_source: str = "tle"

    def summary(self) -> dict:
        d = self.deorbit_mjd
        fin = np.isfinite(d)
        q = {f"p{int(100 * p):02d}": (mjd_to_iso(float(np.quantile(np.where(fin, d, np.inf), p)))[:10]
                                      if np.quantile(np.where(fin, d, np.inf), p) < np.inf else None)
             for p in QUANTILES}
        life = (d - self.epoch_mjd) / 365.25
        return {
            "norad_id": self.norad_id, "at": mjd_to_iso(self.at_mjd), "element_set_epoch": mjd_to_iso(self.epoch_mjd),
            "cb_m2_per_kg": self.cb_m2_per_kg, "cb_source": self.cb_source,
            "cb_sigma_m2_per_kg": self.cb_sigma_m2_per_kg if np.isfinite(self.cb_sigma_m2_per_kg) else None,
            "n_cases": int(d.size), "nominal_deorbit": mjd_to_iso(d[0])[:10] if fin[0] else None,
            "deorbit_quantiles": q,
            "median_lifetime_years": float(np.median(np.where(fin, life, np.inf))),
            "p_deorbit_within_1y": float(np.mean(fin & (life <= 1.0))),
            "p_deorbit_within_5y": float(np.mean(fin & (life <= 5.0))),
            "n_beyond_max_days": int((~fin).sum()), "max_days": self.max_days,
            "space_weather": self.space_weather,
        }


def forecast_object(norad_id: int, table: pd.DataFrame, at_mjd: float, history, *, archive=None,
                    n_dispersed: int = 100, dispersion: float = 0.10, lookback_days: float | None = 30.0,
                    max_days: float = 25 * 365.25, catalog_cb_m2_per_kg: float | None = None,
                    cb_source: str = "tle") -> LifetimeForecast:
    """See the module docstring. Raises :class:`ForecastNotPossible` with the reason.

    ``catalog_cb_m2_per_kg`` (with ``cb_source``, e.g. ``discos``): propagate with this catalog
    C_B instead of the estimate from the element sets (sigma unknown)."""
    from leonid_core.spaceweather.solar_forecast import contemporary_forecast
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    t = table[table["epoch_mjd"] <= at_mjd].sort_values("epoch_mjd")
    if len(t) < 3:
        raise ForecastNotPossible(f"object {norad_id}: fewer than 3 element sets before {mjd_to_iso(at_mjd)[:10]}")
    if at_mjd - float(t["epoch_mjd"].iloc[-1]) > 30:
        raise ForecastNotPossible(f"object {norad_id}: latest element set is more than 30 days before the date")
    row = t.iloc[-1]
    if float(row["sma_alt_km"]) < 300.0:
        raise ForecastNotPossible(f"object {norad_id}: already below 300 km mean SMA altitude")
    if catalog_cb_m2_per_kg is not None:
        cb = catalog_cb_estimate(catalog_cb_m2_per_kg, float(row["epoch_mjd"]), str(norad_id), cb_source)
    else:
        sw_obs = HistoricalSpaceWeather(history)
        inst = instantaneous_cb(t["line1"], t["line2"], sw_obs, epoch_mjd=t["epoch_mjd"].to_numpy(float),
                                object_id=str(norad_id))
        cb = estimate_cb(inst, at_mjd=float(row["epoch_mjd"]), lookback_days=lookback_days)
        if not cb.converged:
            raise ForecastNotPossible(f"object {norad_id}: C_B did not converge: {cb.reason}")
    cases = sample_cases(norad_id, "predictive", n_dispersed, dispersion)
    start = float(row["epoch_mjd"])
    sw = contemporary_forecast(start, flux_k=cases.flux_k, archive=archive, history=history)
    res = propagate(mean_elements_from_row(row), start, cb.cb_m2_per_kg, sw, scale=cases.scale,
                    case=np.arange(cases.n_cases), max_days=max_days)
    d = np.where(res.status == STATUS_DEORBITED, res.deorbit_mjd, np.nan)
    return LifetimeForecast(int(norad_id), float(at_mjd), start, float(cb.cb_m2_per_kg),
                            float(cb.cb_sigma_m2_per_kg), d, cases.scale, cases.flux_k, sw.description,
                            float(max_days), "tle" if catalog_cb_m2_per_kg is None else cb_source)
