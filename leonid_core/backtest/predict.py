"""The backtest of one object and one scenario: truth, start state, C_B, space weather,
dispersed cases, batched propagation -> a predictions table (pure domain, no Prefect).

Scenarios (the whitepaper's three validation steps)
---------------------------------------------------
``perfect``     C_B from the final year (start .. truth), known (observed) space weather.
``historical``  C_B from the ``lookback_days`` (default 30) before the start, known space weather.
``predictive``  C_B as ``historical``; space weather from the MSFC issue published by the
                start date, dispersed per case by ``k ~ N(0, 1)`` multiples of its sigma.

C_B methods (``cb_method``): ``solar-corrected`` (default) estimates C_B and propagates
against NRLMSISE-00 times the solar-activity density correction of
:mod:`leonid_core.drag.solar_correction`, driven by the scenario's own space weather
(observed, or the forecast); ``seed`` is the whitepaper's method (NRLMSISE-00 alone).

Object preparation (scenario-independent, :func:`prepare_object`)
-----------------------------------------------------------------
1. TLE filters 6-8 of the whitepaper on the object's history (orbit regime at the
   first and last element set); object-type/RCS filters belong to catalog filtering.
2. Ground truth: the persistent 300 km crossing of the mean SMA altitude
   (:func:`leonid_core.backtest.truth.find_truth`; decay-date fallback when the history stops
   above 300 km).
3. Start state: the element set nearest before truth - ``lead_days`` (offset reported);
   its SGP4 (Brouwer) mean elements are the propagator's initial mean elements.
4. Instantaneous C_B over the history up to the start (causal: used for the estimated
   scenarios) and over the history up to the truth (perfect knowledge, and the
   manoeuvre check of the prediction year). An object whose prediction year shows a
   manoeuvre (a mean-SMA raise beyond the TLE noise, :mod:`leonid_core.drag.filtering`) is
   excluded with that reason.

Every exclusion is raised as an :class:`ObjectExcluded` naming the object and the reason
(the stages record it in the run's exclusions); nothing is dropped silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from leonid_core.catalog.satcat import apply_tle_filters
from leonid_core.drag.estimation import InstantaneousCb, instantaneous_cb
from leonid_core.drag.filtering import REASON_MANOEUVRE, CbEstimate, estimate_cb, flag_pairs
from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD, SolarDensityCorrection, corrected_pairs, correction_for
from leonid_core.constants import DEORBIT_ALTITUDE_KM
from leonid_core.backtest.dispersion import DispersedCases, sample_cases
from leonid_core.dynamics.propagator import STATUS_DEORBITED, MeanElements, PropagationResult, propagate
from leonid_core.spaceweather.source import SpaceWeatherCoverageError, SpaceWeatherSource
from leonid_core.timeutil import mjd_to_datetime64, mjd_to_iso
from leonid_core.backtest.truth import TruthResult, find_truth, start_state_index
from leonid_core.jsonable import to_jsonable

SCENARIOS = ("perfect", "historical", "predictive")
DEFAULT_LEAD_DAYS = 365.0
DEFAULT_LOOKBACK_DAYS = 30.0
#: cases are propagated at most this multiple of the lead time past the start
DEFAULT_MAX_DURATION_FACTOR = 4.0

PREDICTION_COLUMNS = [
    "norad_id", "scenario", "dispersion", "case", "scale", "flux_k", "predicted_epoch",
    "predicted_mjd", "status", "censor_mjd", "truth_epoch", "truth_mjd", "start_epoch",
    "start_mjd", "cb_m2_per_kg", "cb_sigma_m2_per_kg", "cb_lookback_days",
]


class ObjectExcluded(Exception):
    """An object cannot be backtested; ``reason`` says why (reported, never silent)."""

    def __init__(self, norad_id: int, reason: str):
        super().__init__(f"object {norad_id}: {reason}")
        self.norad_id = int(norad_id)
        self.reason = reason


@dataclass
class ObjectSetup:
    """Scenario-independent backtest inputs of one object (times UTC MJD)."""

    norad_id: int
    truth: TruthResult
    start_index: int
    start_offset_days: float
    start_mjd: float
    elements: MeanElements
    inst_to_start: InstantaneousCb
    inst_to_truth: InstantaneousCb
    decay_mjd: float = float("nan")
    notes: dict = field(default_factory=dict)

    @property
    def truth_mjd(self) -> float:
        return float(self.truth.truth_mjd)

    @property
    def remaining_days(self) -> float:
        return self.truth_mjd - self.start_mjd


def mean_elements_from_row(row) -> MeanElements:
    """A tidy TLE row (see :mod:`leonid_core.elements.tidy`) -> the propagator's mean elements.

    Uses SGP4's (Brouwer, un-Kozai'd) mean semi-major axis ``sma_km`` and the TLE's mean
    e, i, RAAN, argument of perigee: the same definition of "mean SMA" as the truth.
    """
    return MeanElements(
        a_km=float(row["sma_km"]),
        e=float(row["eccentricity"]),
        inc_rad=np.deg2rad(float(row["inclination_deg"])),
        raan_rad=np.deg2rad(float(row["raan_deg"])),
        argp_rad=np.deg2rad(float(row["argp_deg"])),
    )


def prepare_object(
    norad_id: int,
    table: pd.DataFrame,
    decay_mjd: float | None,
    space_weather: SpaceWeatherSource,
    *,
    lead_days: float = DEFAULT_LEAD_DAYS,
    threshold_km: float = DEORBIT_ALTITUDE_KM,
    check_manoeuvres: bool = True,
) -> ObjectSetup:
    """Steps 1-4 of the module docstring. Raises :class:`ObjectExcluded` with the reason."""
    norad_id = int(norad_id)
    if table is None or len(table) == 0:
        raise ObjectExcluded(norad_id, "no element sets")
    table = table.sort_values("epoch_mjd").reset_index(drop=True)
    filt = apply_tle_filters([norad_id], {norad_id: table})
    if norad_id not in filt.selected:
        failed = [f for f, ids in filt.removed.items() if norad_id in ids]
        desc = {s.filter: s.description for s in filt.steps}
        raise ObjectExcluded(norad_id, "failed TLE filter " + "; ".join(
            f"{f} (requires: {desc.get(f, '?')})" for f in failed))

    epoch = table["epoch_mjd"].to_numpy(float)
    try:
        truth = find_truth(epoch, table["sma_alt_km"].to_numpy(float), decay_mjd,
                           threshold_km=threshold_km, label=f"object {norad_id}")
    except ValueError as exc:
        raise ObjectExcluded(norad_id, f"no ground truth: {exc}") from None
    if truth.truth_mjd - lead_days < epoch[0]:
        raise ObjectExcluded(
            norad_id,
            f"history starts {mjd_to_iso(epoch[0])[:10]}, less than {lead_days:g} days before the "
            f"300 km crossing {mjd_to_iso(truth.truth_mjd)[:10]}",
        )
    idx, offset = start_state_index(epoch, truth.truth_mjd, lead_days)
    start_mjd = float(epoch[idx])

    before_start = table.iloc[: idx + 1]
    to_truth = table[table["epoch_mjd"] <= truth.truth_mjd]
    try:
        inst_start = instantaneous_cb(before_start["line1"], before_start["line2"], space_weather,
                                      epoch_mjd=before_start["epoch_mjd"].to_numpy(float),
                                      object_id=str(norad_id))
        inst_truth = instantaneous_cb(to_truth["line1"], to_truth["line2"], space_weather,
                                      epoch_mjd=to_truth["epoch_mjd"].to_numpy(float),
                                      object_id=str(norad_id))
    except SpaceWeatherCoverageError as exc:
        raise ObjectExcluded(norad_id, f"space weather: {exc}") from None

    setup = ObjectSetup(
        norad_id=norad_id, truth=truth, start_index=int(idx), start_offset_days=float(offset),
        start_mjd=start_mjd, elements=mean_elements_from_row(table.iloc[idx]),
        inst_to_start=inst_start, inst_to_truth=inst_truth,
        decay_mjd=float("nan") if decay_mjd is None else float(decay_mjd),
        notes={"truth_method": truth.method},
    )
    if check_manoeuvres:
        flagged = flag_pairs(inst_truth, at_mjd=truth.truth_mjd)
        year = flagged[(flagged["t2_mjd"] > start_mjd) & (flagged["t1_mjd"] < truth.truth_mjd)]
        man = year[year["filter_reason"] == REASON_MANOEUVRE] if "filter_reason" in year else year.iloc[:0]
        if len(man):
            raise ObjectExcluded(
                norad_id,
                f"manoeuvre in the prediction year: {len(man)} mean-SMA raise(s) beyond the TLE "
                f"noise, first {mjd_to_iso(float(man['t1_mjd'].iloc[0]))[:10]}",
            )
    return setup


def cb_for_scenario(setup: ObjectSetup, scenario: str, lookback_days: float = DEFAULT_LOOKBACK_DAYS,
                    correction: SolarDensityCorrection | None = None, space_weather=None) -> CbEstimate:
    """The C_B estimate a scenario uses (raises ObjectExcluded if it does not converge).

    ``correction``: estimate against the corrected density (its pair factors from the
    observed ``space_weather`` the pairs were computed with); None = the seed method."""
    def inst(i):
        return i if correction is None else corrected_pairs(i, correction, space_weather)

    if scenario == "perfect":
        est = estimate_cb(inst(setup.inst_to_truth), at_mjd=setup.truth_mjd, lookback_days=setup.remaining_days)
    elif scenario in ("historical", "predictive"):
        est = estimate_cb(inst(setup.inst_to_start), at_mjd=setup.start_mjd, lookback_days=lookback_days)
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
                           solar_forecast: str = "default"):
    """Known (observed) space weather for perfect/historical; for predictive the solar-cycle
    forecast of method ``solar_forecast`` (:mod:`leonid_core.spaceweather.forecast_methods`:
    msfc, anchored, default) made from the MSFC issues published and the observations made
    by ``start_mjd`` only."""
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    if scenario in ("perfect", "historical"):
        return HistoricalSpaceWeather(history)
    if scenario == "predictive":
        from leonid_core.spaceweather.forecast_methods import contemporary_source, resolve_method
        method = resolve_method(solar_forecast)
        try:
            return contemporary_source(method, start_mjd, flux_k=flux_k, archive=archive, history=history)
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
) -> ObjectPrediction:
    """C_B for the scenario, the dispersed cases, the scenario's space weather, propagation.

    ``solar_forecast``: the predictive scenario's solar-cycle forecast method (msfc, anchored,
    default = anchored).

    ``cb``: a C_B from elsewhere (e.g. a catalog, :func:`leonid_core.backtest.cb_source.catalog_cb_estimate`)
    used instead of the scenario's estimate from the element sets.
    ``cb_method``: ``solar-corrected`` (default) or ``seed``; ``coefficients`` override the
    correction's fitted defaults (out-of-sample studies fit them on training objects). The
    correction also applies in propagation when ``cb`` is given.
    """
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    correction = correction_for(cb_method, coefficients)
    if cb is None:
        cb = cb_for_scenario(setup, scenario, lookback_days, correction,
                             None if correction is None else HistoricalSpaceWeather(history))
    cases = sample_cases(setup.norad_id, scenario, n_dispersed, dispersion)  # case 0 nominal
    try:
        sw = scenario_space_weather(scenario, history, setup.start_mjd, cases.flux_k, archive, solar_forecast)
    except ValueError as exc:
        raise ObjectExcluded(setup.norad_id, str(exc)) from None
    try:
        df, res = run_cases(setup, cb, sw, cases, scenario=scenario, max_duration_days=max_duration_days,
                            record_history=record_history, correction=correction)
    except SpaceWeatherCoverageError as exc:
        raise ObjectExcluded(setup.norad_id, f"space weather: {exc}") from None
    return ObjectPrediction(predictions=df, cb=cb, result=res, space_weather=sw.description)


# --------------------------------------------------------------------------- serialisation
def setup_to_artefact(setup: ObjectSetup) -> tuple[dict, dict[str, pd.DataFrame]]:
    """An ObjectSetup as (JSON-ready meta, {name: table}) for the artefact store."""
    import dataclasses

    truth = {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
             for k, v in dataclasses.asdict(setup.truth).items()}
    el = setup.elements
    meta = {
        "norad_id": setup.norad_id,
        "truth": truth,
        "start_index": setup.start_index,
        "start_offset_days": setup.start_offset_days,
        "start_mjd": setup.start_mjd,
        "elements": {"a_km": float(el.a_km), "e": float(el.e), "inc_rad": float(el.inc_rad),
                     "raan_rad": float(el.raan_rad), "argp_rad": float(el.argp_rad)},
        "decay_mjd": None if not np.isfinite(setup.decay_mjd) else setup.decay_mjd,
        "notes": setup.notes,
        "counts_to_start": to_jsonable(setup.inst_to_start.counts, "counts_to_start"),
        "counts_to_truth": to_jsonable(setup.inst_to_truth.counts, "counts_to_truth"),
    }
    tables = {
        "sets_to_start": setup.inst_to_start.sets, "pairs_to_start": setup.inst_to_start.pairs,
        "sets_to_truth": setup.inst_to_truth.sets, "pairs_to_truth": setup.inst_to_truth.pairs,
    }
    return meta, tables


def setup_from_artefact(meta: dict, tables: dict[str, pd.DataFrame]) -> ObjectSetup:
    t = {k: (float("nan") if v is None else v) for k, v in meta["truth"].items()}
    nid = str(meta["norad_id"])
    return ObjectSetup(
        norad_id=int(meta["norad_id"]),
        truth=TruthResult(**t),
        start_index=int(meta["start_index"]),
        start_offset_days=float(meta["start_offset_days"]),
        start_mjd=float(meta["start_mjd"]),
        elements=MeanElements(**meta["elements"]),
        inst_to_start=InstantaneousCb(tables["sets_to_start"], tables["pairs_to_start"],
                                      dict(meta["counts_to_start"]), nid),
        inst_to_truth=InstantaneousCb(tables["sets_to_truth"], tables["pairs_to_truth"],
                                      dict(meta["counts_to_truth"]), nid),
        decay_mjd=float("nan") if meta.get("decay_mjd") is None else float(meta["decay_mjd"]),
        notes=dict(meta.get("notes", {})),
    )
