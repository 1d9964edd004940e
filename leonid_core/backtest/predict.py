"""The backtest of one object and one scenario: truth, start state, C_B, space weather,
dispersed cases, batched propagation -> a predictions table (pure domain, no Prefect).

Scenarios (the whitepaper's three validation steps)
---------------------------------------------------
``perfect``     C_B from the final year (start .. truth), known (observed) space weather.
``historical``  C_B from the ``lookback_days`` (default 30) before the start, known space weather.
``predictive``  C_B from the same window, its densities driven by the space weather as known
                at the start (observed to the start, the scenario's forecast after it:
                :mod:`leonid_core.spaceweather.known_at_start`); space weather from the
                solar-cycle forecast made at the start, dispersed per case by ``k ~ N(0, 1)``
                multiples of its sigma.

C_B methods (``cb_method``): ``solar-corrected`` (default) estimates C_B and propagates
against NRLMSISE-00 times the solar-activity density correction of
:mod:`leonid_core.drag.solar_correction` (a power law in F81), driven by the scenario's own space
weather (observed, or the forecast); ``response-corrected`` the same with the response-fraction
form of :mod:`leonid_core.drag.response_correction` (which also follows the state's altitude);
``seed`` is the whitepaper's method (NRLMSISE-00 alone).

Object preparation (scenario-independent): :mod:`leonid_core.backtest.setup`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from leonid_core.backtest.setup import ObjectExcluded, ObjectSetup
from leonid_core.drag.filtering import CbEstimate, estimate_cb
from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD, SolarDensityCorrection, corrected_pairs, correction_for
from leonid_core.constants import DEORBIT_ALTITUDE_KM
from leonid_core.backtest.dispersion import DispersedCases, sample_cases
from leonid_core.dynamics.propagator import STATUS_DEORBITED, PropagationResult, propagate
from leonid_core.spaceweather.source import SpaceWeatherCoverageError, SpaceWeatherSource
from leonid_core.timeutil import mjd_to_datetime64, mjd_to_iso

from leonid_core.backtest.scenarios import DEFAULT_LOOKBACK_DAYS, SCENARIOS
#: cases are propagated at most this multiple of the lead time past the start
DEFAULT_MAX_DURATION_FACTOR = 4.0

PREDICTION_COLUMNS = [
    "norad_id", "scenario", "dispersion", "case", "scale", "flux_k", "predicted_epoch",
    "predicted_mjd", "status", "censor_mjd", "truth_epoch", "truth_mjd", "start_epoch",
    "start_mjd", "cb_m2_per_kg", "cb_sigma_m2_per_kg", "cb_lookback_days",
]


def cb_for_scenario(setup: ObjectSetup, scenario: str, lookback_days: float = DEFAULT_LOOKBACK_DAYS,
                    correction: SolarDensityCorrection | None = None, space_weather=None, *,
                    known_at_start=None) -> CbEstimate:
    """The C_B estimate a scenario uses (raises ObjectExcluded if it does not converge).

    ``correction``: estimate against the corrected density (its pair factors from the
    observed ``space_weather`` the pairs were computed with); None = the seed method.

    Space weather of the C_B window: ``perfect`` and ``historical`` are defined with the
    observed space weather over the prediction, so their pairs keep the drivers of the set-up
    (NRLMSISE-00's centred 81-day F10.7, which reaches up to 40 days past each pair).
    ``predictive`` must not see anything observed after the start: ``known_at_start`` (required
    there; :func:`leonid_core.spaceweather.known_at_start.known_at_start_source`, observed to the
    start and the scenario's forecast after it) recomputes every pair ending within
    :data:`~leonid_core.spaceweather.known_at_start.CENTRED_REACH_DAYS` of the start and supplies
    the correction's factors."""
    if scenario == "predictive":
        if known_at_start is None:
            raise ValueError("the predictive scenario's C_B needs the space weather as known at the start "
                             "(known_at_start): the observed record reaches past the start")
        from leonid_core.drag.estimation import recompute_pairs
        from leonid_core.spaceweather.known_at_start import CENTRED_REACH_DAYS

        space_weather = known_at_start
        base = recompute_pairs(setup.inst_to_start, known_at_start,
                               np.floor(setup.start_mjd) - CENTRED_REACH_DAYS - 1.0)
    else:
        base = setup.inst_to_start

    def inst(i):
        return i if correction is None else corrected_pairs(i, correction, space_weather)

    if scenario == "perfect":
        est = estimate_cb(inst(setup.inst_to_truth), at_mjd=setup.truth_mjd, lookback_days=setup.remaining_days)
    elif scenario in ("historical", "predictive"):
        est = estimate_cb(inst(base), at_mjd=setup.start_mjd, lookback_days=lookback_days)
    else:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")
    if not est.converged:
        raise ObjectExcluded(setup.norad_id, f"C_B did not converge ({scenario}): {est.reason}")
    return est


def run_cases(
    setup: ObjectSetup,
    cb: CbEstimate,
    space_weather: SpaceWeatherSource,
    cases: DispersedCases,
    *,
    scenario: str,
    max_duration_days: float | None = None,
    threshold_km: float = DEORBIT_ALTITUDE_KM,
    record_history: bool = False,
    correction: SolarDensityCorrection | None = None,
) -> tuple[pd.DataFrame, PropagationResult]:
    """Propagate all cases of one object in one batched call -> predictions rows."""
    max_days = (DEFAULT_MAX_DURATION_FACTOR * setup.remaining_days
                if max_duration_days is None else float(max_duration_days))
    per_case_sw = scenario == "predictive"
    res = propagate(
        setup.elements, setup.start_mjd, cb.cb_m2_per_kg, space_weather,
        scale=cases.scale, case=np.arange(cases.n_cases) if per_case_sw else None,
        max_days=max_days, threshold_km=threshold_km, stop_at_coverage_end=True,
        record_history=record_history, density_factor=correction,
    )
    n = cases.n_cases
    deorbited = res.status == STATUS_DEORBITED
    censor = np.where(deorbited, np.nan, res.final_mjd)
    pred_epoch = np.where(deorbited, mjd_to_datetime64(np.nan_to_num(res.deorbit_mjd)),
                          np.datetime64("NaT", "ns"))
    df = pd.DataFrame({
        "norad_id": np.full(n, setup.norad_id, dtype=np.int64),
        "scenario": scenario,
        "dispersion": float(cases.dispersion),
        "case": np.arange(n, dtype=np.int64),
        "scale": cases.scale,
        "flux_k": cases.flux_k,
        "predicted_epoch": pred_epoch.astype("datetime64[ns]"),
        "predicted_mjd": res.deorbit_mjd,
        "status": res.status.astype(str),
        "censor_mjd": censor,
        "truth_epoch": mjd_to_datetime64(np.full(n, setup.truth_mjd)),
        "truth_mjd": setup.truth_mjd,
        "start_epoch": mjd_to_datetime64(np.full(n, setup.start_mjd)),
        "start_mjd": setup.start_mjd,
        "cb_m2_per_kg": cb.cb_m2_per_kg,
        "cb_sigma_m2_per_kg": cb.cb_sigma_m2_per_kg,
        "cb_lookback_days": float(cb.lookback_days) if cb.lookback_days is not None else np.nan,
    })
    return df[PREDICTION_COLUMNS], res


def scenario_space_weather(scenario: str, history, start_mjd: float, flux_k: np.ndarray, archive=None,
                           solar_forecast: str = "default", fluctuations: str = "none", seam: str | None = None):
    """Known (observed) space weather for perfect/historical; for predictive the solar-cycle
    forecast of method ``solar_forecast`` (:mod:`leonid_core.spaceweather.forecast_methods`:
    msfc, anchored, default) made from the MSFC issues published and the observations made
    by ``start_mjd`` only, with the driver ``fluctuations`` of
    :mod:`leonid_core.spaceweather.fluctuations` (``bootstrap``, or ``none``: the smooth forecast)
    and the ``seam`` of :mod:`leonid_core.spaceweather.solar_forecast` (None: its default)."""
    from leonid_core.spaceweather.history import historical_space_weather

    if scenario in ("perfect", "historical"):
        return historical_space_weather(history)
    if scenario == "predictive":
        from leonid_core.spaceweather.forecast_methods import contemporary_source, resolve_method
        method = resolve_method(solar_forecast)
        try:
            from leonid_core.spaceweather.fluctuations import with_fluctuations

            kw = {} if seam is None else {"seam": seam}
            sw = contemporary_source(method, start_mjd, flux_k=flux_k, archive=archive, history=history, **kw)
            return with_fluctuations(sw, history, fluctuations)
        except ValueError as exc:  # no issue published yet (before 1999-03), stale, gaps
            raise ValueError(f"no contemporary {method} solar-cycle forecast at {mjd_to_iso(start_mjd)[:10]}: "
                             f"{exc}") from None
    raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")


@dataclass
class ObjectPrediction:
    """Predictions of one object for one scenario/dispersion, plus what produced them."""

    predictions: pd.DataFrame
    cb: CbEstimate
    result: PropagationResult
    space_weather: str


def predict_object(
    setup: ObjectSetup,
    scenario: str,
    dispersion: float,
    n_dispersed: int,
    history,
    *,
    archive=None,
    lookback_days: float = DEFAULT_LOOKBACK_DAYS,
    max_duration_days: float | None = None,
    record_history: bool = False,
    cb: CbEstimate | None = None,
    solar_forecast: str = "default",
    cb_method: str = DEFAULT_CB_METHOD,
    coefficients=None,
    fluctuations: str = "none",
) -> ObjectPrediction:
    """C_B for the scenario, the dispersed cases, the scenario's space weather, propagation.

    ``solar_forecast``: the predictive scenario's solar-cycle forecast method (msfc, anchored,
    analog, default = analog); ``fluctuations``: its driver fluctuations (``bootstrap`` or ``none``,
    :mod:`leonid_core.spaceweather.fluctuations`).

    ``cb``: a C_B from elsewhere (e.g. a catalog, :func:`leonid_core.backtest.cb_source.catalog_cb_estimate`)
    used instead of the scenario's estimate from the element sets.
    ``cb_method``: ``solar-corrected`` (default), ``response-corrected`` or ``seed``
    (:data:`leonid_core.drag.solar_correction.CB_METHODS`); ``coefficients`` override the
    correction's fitted defaults (out-of-sample studies fit them on training objects). The
    correction also applies in propagation when ``cb`` is given.
    """
    from leonid_core.spaceweather.history import historical_space_weather

    correction = correction_for(cb_method, coefficients)
    cases = sample_cases(setup.norad_id, scenario, n_dispersed, dispersion)  # case 0 nominal
    try:
        sw = scenario_space_weather(scenario, history, setup.start_mjd, cases.flux_k, archive, solar_forecast,
                                    fluctuations)
    except ValueError as exc:
        raise ObjectExcluded(setup.norad_id, str(exc)) from None
    if cb is None:
        known = None
        if scenario == "predictive":  # C_B window drivers as known at the start: observed, then sw's nominal
            from leonid_core.spaceweather.known_at_start import known_at_start_source

            known = known_at_start_source(history, sw, setup.start_mjd)
        try:
            cb = cb_for_scenario(setup, scenario, lookback_days, correction,
                                 None if correction is None else historical_space_weather(history),
                                 known_at_start=known)
        except SpaceWeatherCoverageError as exc:
            raise ObjectExcluded(setup.norad_id, f"space weather: {exc}") from None
    try:
        df, res = run_cases(setup, cb, sw, cases, scenario=scenario, max_duration_days=max_duration_days,
                            record_history=record_history, correction=correction)
    except SpaceWeatherCoverageError as exc:
        raise ObjectExcluded(setup.norad_id, f"space weather: {exc}") from None
    return ObjectPrediction(predictions=df, cb=cb, result=res, space_weather=sw.description)


