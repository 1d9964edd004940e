"""Operational use: the deorbit-date distribution of an object flying at a given date.

latest element set at or before ``at`` -> C_B from the element sets up to ``at`` (all data
by default, or the ``lookback_days`` window ending at the latest element set; only pairs the
observed space weather covers: pairs after its last observed day are counted and skipped) ->
space weather: observed to its last observed day, then the solar-cycle forecast of method
``solar_forecast`` (:mod:`leonid_core.spaceweather.forecast_methods`; ``default`` = analog:
the MSFC issue published by the element-set epoch anchored to the observed recent level and
averaged with a phase-analog regression on the observed record, :mod:`leonid_core.spaceweather.analog`;
``anchored`` the first alone; ``msfc``: that issue as published) joined to those
observations (the gap between the last observed day and the element set is stated, and
beyond the issue the phase-continued climatology) ->
``n`` dispersed cases (drag scale and flux multiple, as the predictive backtest) -> the
distribution of the epoch the mean SMA altitude falls below 300 km.

Data ages are measured against ``at`` and reported with every forecast (element set, last
observed space-weather day, MSFC issue publication); ages above the thresholds of
:class:`AgeThresholds` become warnings. An element set older than ``max_tle_age_days`` means
the object is not (known to be) flying at ``at``: it is not forecast, with that reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from leonid_core.backtest.cb_source import catalog_cb_estimate
from leonid_core.backtest.dispersion import sample_cases
from leonid_core.backtest.setup import mean_elements_from_row
from leonid_core.drag.estimation import instantaneous_cb
from leonid_core.drag.filtering import estimate_cb
from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD, correction_for
from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate
from leonid_core.timeutil import datetime64_to_mjd, mjd_to_iso
from leonid_core.errors import LeonidError

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
#: horizons of the deorbit probabilities [years after ``at``]
HORIZONS_YEARS = (1, 5, 25)
DAYS_PER_YEAR = 365.25


class ForecastNotPossible(LeonidError, ValueError):
    """The object cannot be forecast at that date (reason in the message)."""


@dataclass(frozen=True)
class AgeThresholds:
    """Data ages [days before ``at``] above which a forecast carries a warning
    (``max_tle_age_days``: above it the object is not forecast at all)."""

    tle_warn_days: float = 3.0
    space_weather_warn_days: float = 7.0
    msfc_issue_warn_days: float = 62.0
    max_tle_age_days: float = 30.0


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
    inputs: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    def summary(self) -> dict:
        d = self.deorbit_mjd
        fin = np.isfinite(d)
        with np.errstate(invalid="ignore"):  # between two cases beyond the horizon: inf - inf -> None
            qv = np.quantile(np.where(fin, d, np.inf), QUANTILES)
        q = {f"p{int(round(100 * p)):02d}": (mjd_to_iso(float(v))[:10] if np.isfinite(v) else None)
             for p, v in zip(QUANTILES, qv)}
        life = (d - self.at_mjd) / DAYS_PER_YEAR  # years after the forecast date
        out = {
            "norad_id": self.norad_id, "at": mjd_to_iso(self.at_mjd), "element_set_epoch": mjd_to_iso(self.epoch_mjd),
            "cb_m2_per_kg": self.cb_m2_per_kg, "cb_source": self.cb_source,
            "cb_sigma_m2_per_kg": _finite_or_none(self.cb_sigma_m2_per_kg),
            "n_cases": int(d.size), "nominal_deorbit": mjd_to_iso(d[0])[:10] if fin[0] else None,
            "deorbit_quantiles": q,
            "deorbit_quantiles_mjd": {k: _finite_or_none(v) for k, v in zip(q, qv)},
            # None when the median case is still in orbit after max_days (n_beyond_max_days says how many)
            "median_lifetime_years": _finite_or_none(np.median(np.where(fin, life, np.inf))),
        }
        for h in HORIZONS_YEARS:
            out[f"p_deorbit_within_{h}y"] = float(np.mean(fin & (life <= h)))
        out |= {"n_beyond_max_days": int((~fin).sum()), "max_days": self.max_days,
                "space_weather": self.space_weather, "inputs": self.inputs, "warnings": list(self.warnings)}
        return out


def _finite_or_none(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def forecast_source(method: str, start_mjd: float, flux_k, archive, history):
    """The forecast space-weather source of solar-cycle forecast ``method`` from ``start_mjd``
    -> (source, resolved method, the AnchoredForecast / AnalogForecast or None): the newest MSFC issue
    published by then (anchored, analog: corrected by that method, whose anchor may be older than 3 months
    when the observations end earlier -- its correction then enters decayed), joined to the last
    observed day before the start however old. ValueError when no forecast can be made."""
    from leonid_core.spaceweather.forecast_methods import resolve_method
    from leonid_core.spaceweather.msfc import select_issue
    from leonid_core.spaceweather.solar_forecast import ForecastSpaceWeather

    method = resolve_method(method)
    issue, anchored = select_issue(archive, start_mjd), None
    if method == "anchored":
        from leonid_core.spaceweather.anchored import anchored_forecast

        anchored = anchored_forecast(archive, history, float(start_mjd), max_anchor_age_months=None)
        issue = anchored.issue
    elif method == "analog":
        from leonid_core.spaceweather.analog import analog_forecast

        anchored = analog_forecast(archive, history, float(start_mjd), max_anchor_age_months=None)
        issue = anchored.issue
    sw = ForecastSpaceWeather(history, issue, float(start_mjd), flux_k, max_obs_gap_days=np.inf,
                              max_issue_age_days=None)
    return sw, method, anchored


def last_observed_mjd(history, at_mjd: float) -> float:
    """End (UTC MJD) of the last day flagged observed in a space-weather history that ends by
    ``at_mjd`` (what was known at that date)."""
    ends = datetime64_to_mjd(np.asarray(history.dates, dtype="datetime64[D]") + 1)
    obs = np.asarray(history.observed, bool) & np.isfinite(np.asarray(history.f107_obs, float)) & (ends <= at_mjd)
    if not obs.any():
        raise ForecastNotPossible(f"{history.source}: no observed day before {mjd_to_iso(at_mjd)[:10]}")
    return float(ends[np.nonzero(obs)[0][-1]])


def cb_from_element_sets(norad_id: int, t: pd.DataFrame, history, t_obs_mjd: float,
                         lookback_days: float | None = None, correction=None, *, forecast=None,
                         start_mjd: float | None = None):
    """Filtered C_B from the element sets ``t`` (sorted, up to the date) that the observed space
    weather covers (epoch <= ``t_obs_mjd``) -> (estimate, end of its window [MJD], number skipped).
    ``correction`` (:class:`leonid_core.drag.solar_correction.SolarDensityCorrection`): estimate
    against the corrected density (None: the seed method).

    ``forecast`` (the forecast space-weather source from ``start_mjd``): the pairs' densities use
    the space weather as known at ``start_mjd`` (:mod:`leonid_core.spaceweather.known_at_start`:
    observed days up to then, the forecast's nominal after), so the 81-day centred F10.7 of the
    last pairs never reads observations after the forecast's start; None: the observed record
    alone (only for dates whose following 40 days are observed, e.g. studies)."""
    from leonid_core.drag.solar_correction import corrected_pairs
    from leonid_core.spaceweather.history import historical_space_weather

    t_cb = t[t["epoch_mjd"] <= t_obs_mjd]
    n_skipped = int(len(t) - len(t_cb))
    if len(t_cb) < 3:
        raise ForecastNotPossible(f"object {norad_id}: fewer than 3 element sets up to the last observed "
                                  f"space-weather day {mjd_to_iso(t_obs_mjd)[:10]} for C_B")
    if forecast is None:
        observed = historical_space_weather(history)
    else:
        from leonid_core.spaceweather.known_at_start import known_at_start_source

        observed = known_at_start_source(history, forecast, float(start_mjd))
    inst = instantaneous_cb(t_cb["line1"], t_cb["line2"], observed,
                            epoch_mjd=t_cb["epoch_mjd"].to_numpy(float), object_id=str(norad_id))
    if correction is not None:
        inst = corrected_pairs(inst, correction, observed)
    cb_end = float(t_cb["epoch_mjd"].iloc[-1])
    cb = estimate_cb(inst, at_mjd=cb_end, lookback_days=lookback_days)
    if not cb.converged:
        raise ForecastNotPossible(f"object {norad_id}: C_B did not converge: {cb.reason}")
    return cb, cb_end, n_skipped


def forecast_object(norad_id: int, table: pd.DataFrame, at_mjd: float, history, *, archive=None,
                    n_dispersed: int = 100, dispersion: float = 0.25, lookback_days: float | None = None,
                    max_days: float = 26 * DAYS_PER_YEAR, ages: AgeThresholds = AgeThresholds(),
                    source_file: str | None = None, catalog_cb_m2_per_kg: float | None = None,
                    cb_source: str = "tle", cb_method: str = DEFAULT_CB_METHOD,
                    solar_forecast: str = "default", driver_fluctuations: str = "none") -> LifetimeForecast:
    """See the module docstring. Raises :class:`ForecastNotPossible` with the reason.

    ``driver_fluctuations`` (:mod:`leonid_core.spaceweather.fluctuations`): ``none`` (the smooth
    forecast level) or ``bootstrap`` (each dispersed case's drivers carry day-to-day and storm
    fluctuations block-bootstrapped from the observed record before the start, the nominal case 0
    too; the C_B window's drivers keep the smooth level).

    ``catalog_cb_m2_per_kg`` (with ``cb_source``, e.g. ``discos``): propagate with this catalog
    C_B instead of the estimate from the element sets (sigma unknown). ``cb_method``
    (``solar-corrected``, the default, ``response-corrected`` or ``seed``) as in the backtest: the
    density correction of
    :mod:`leonid_core.drag.solar_correction` in the C_B estimate and the propagation."""
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.spaceweather.fluctuations import check_fluctuations, with_fluctuations
    from leonid_core.spaceweather.forecast_methods import resolve_method
    from leonid_core.spaceweather.msfc import select_issue

    driver_fluctuations = check_fluctuations(driver_fluctuations)
    day = mjd_to_iso(at_mjd)[:10]
    t = table[table["epoch_mjd"] <= at_mjd].sort_values("epoch_mjd")
    if len(t) < 3:
        raise ForecastNotPossible(f"object {norad_id}: fewer than 3 element sets before {day} ({len(t)})")
    row = t.iloc[-1]
    start = float(row["epoch_mjd"])
    tle_age = at_mjd - start
    if tle_age > ages.max_tle_age_days:
        raise ForecastNotPossible(f"object {norad_id}: latest element set before {day} is from "
                                  f"{mjd_to_iso(start)[:10]}, {tle_age:.0f} days old (max {ages.max_tle_age_days:g}): "
                                  "not known to be flying")
    if float(row["sma_alt_km"]) < 300.0:
        raise ForecastNotPossible(f"object {norad_id}: already below 300 km mean SMA altitude "
                                  f"({float(row['sma_alt_km']):.1f} km at {mjd_to_iso(start)[:16]})")
    warnings = []
    if tle_age > ages.tle_warn_days:
        warnings.append(f"element set {tle_age:.1f} days old (threshold {ages.tle_warn_days:g})")

    # space weather: observed to its last observed day, the forecast beyond
    t_obs = last_observed_mjd(history, at_mjd)
    sw_gap = start - t_obs
    sw_age = at_mjd - t_obs
    if sw_age > ages.space_weather_warn_days:
        warnings.append(f"observed space weather ends {mjd_to_iso(t_obs)[:10]}, {sw_age:.0f} days before {day} "
                        f"(threshold {ages.space_weather_warn_days:g}): the forecast fills the gap")
    archive = default_archive() if archive is None else archive
    try:
        issue = select_issue(archive, start)
    except ValueError as exc:
        raise ForecastNotPossible(f"object {norad_id}: {exc}") from None
    issue_age = at_mjd - issue.published_mjd()
    if issue_age > ages.msfc_issue_warn_days:
        warnings.append(f"MSFC issue {issue.name} published {issue_age:.0f} days before {day} "
                        f"(threshold {ages.msfc_issue_warn_days:g})")

    correction = correction_for(cb_method)
    cases = sample_cases(norad_id, "predictive", n_dispersed, dispersion)
    try:
        sw, method, anchored = forecast_source(solar_forecast, start, cases.flux_k, archive, history)
    except ValueError as exc:  # e.g. the last 3 complete observed months are older than the issue's rows
        raise ForecastNotPossible(f"object {norad_id}: {resolve_method(solar_forecast)} solar-cycle forecast not "
                                  f"possible: {exc} (--solar-forecast msfc uses the MSFC issue as published)") from None
    if catalog_cb_m2_per_kg is not None:
        cb = catalog_cb_estimate(catalog_cb_m2_per_kg, start, str(norad_id), cb_source)
        cb_end, n_skipped = start, 0
    else:  # C_B window drivers as known at the start: observed, then the forecast's nominal
        cb, cb_end, n_skipped = cb_from_element_sets(norad_id, t, history, t_obs, lookback_days, correction,
                                                     forecast=sw, start_mjd=start)
    if n_skipped:
        warnings.append(f"{n_skipped} element set(s) after the last observed space-weather day not used for C_B")
    try:
        sw = with_fluctuations(sw, history, driver_fluctuations)
    except ValueError as exc:  # too short a record before the start for the pool
        raise ForecastNotPossible(f"object {norad_id}: driver fluctuations not possible: {exc}") from None
    res = propagate(mean_elements_from_row(row), start, cb.cb_m2_per_kg, sw, scale=cases.scale,
                    case=np.arange(cases.n_cases), max_days=max_days, density_factor=correction)
    d = np.where(res.status == STATUS_DEORBITED, res.deorbit_mjd, np.nan)
    inputs = {
        "element_sets_file": source_file, "element_set_epoch": mjd_to_iso(start), "element_set_age_days": tle_age,
        "n_element_sets_to_date": int(len(t)),
        "cb_window": (f"catalog ({cb_source})" if catalog_cb_m2_per_kg is not None
                      else "all data" if lookback_days is None else f"{lookback_days:g} days"),
        "cb_window_end": mjd_to_iso(cb_end), "cb_element_sets_skipped_after_observed_sw": n_skipped,
        "space_weather_file": str(history.source).split(" ")[0], "space_weather_last_observed": mjd_to_iso(t_obs)[:10],
        "space_weather_age_days": sw_age, "forecast_gap_days": max(sw_gap, 0.0),
        "msfc_issue": issue.name, "msfc_issue_published": mjd_to_iso(issue.published_mjd())[:10],
        "msfc_issue_age_days": issue_age, "dispersion": float(dispersion), "solar_forecast": method,
        "cb_method": cb_method, "driver_fluctuations": driver_fluctuations,
    }
    if anchored is not None:
        inputs["anchored_forecast"] = (anchored.anchored if method == "analog" else anchored).describe()
        if method == "analog":
            inputs["analog_forecast"] = anchored.describe()
    return LifetimeForecast(int(norad_id), float(at_mjd), start, float(cb.cb_m2_per_kg),
                            float(cb.cb_sigma_m2_per_kg), d, cases.scale, cases.flux_k, sw.description,
                            float(max_days), "tle" if catalog_cb_m2_per_kg is None else cb_source, inputs, warnings)
