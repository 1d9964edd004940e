"""From a predictions table to per-object scores and the ensemble summary.

Everything in a run's ``summary.json`` is recomputed here from ``predictions.parquet``
alone (the columns of :data:`leonid_core.backtest.predict.PREDICTION_COLUMNS`), so any reported
number can be rebuilt from the artefact: ``score_predictions(pd.read_parquet(path))``.

Censored cases (a case that did not reach 300 km before the end of its propagation:
status ``max_duration`` or ``coverage_end``) carry ``predicted_mjd = NaN`` and their
``censor_mjd``; they are scored at their censoring epoch (a lower bound on their deorbit
epoch, see :func:`leonid_core.backtest.scoring.apply_censoring`) and counted.
Bootstrap seeds are per object and scenario (:func:`leonid_core.backtest.dispersion.stable_seed`),
so an object's scores do not depend on which other objects are in the run.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from leonid_core.backtest.dispersion import stable_seed
from leonid_core.backtest.scoring import (
    DEFAULT_N_BOOT,
    apply_censoring,
    calibration_ecdf,
    percentile_histogram,
    score_objects,
    summarise,
)


def prediction_matrix(pred: pd.DataFrame):
    """(norad_ids (m,), predicted (m, n) with censored cases filled, n_censored (m,),
    truth (m,), start (m,)) from a predictions table of ONE scenario and dispersion."""
    if pred.empty:
        raise ValueError("predictions table is empty")
    keys = pred[["scenario", "dispersion"]].drop_duplicates()
    if len(keys) != 1:
        raise ValueError(f"predictions mix {len(keys)} scenario/dispersion combinations; score them separately")
    pred = pred.sort_values(["norad_id", "case"])
    ids = np.sort(pred["norad_id"].unique())
    n_per = pred.groupby("norad_id")["case"].count()
    if n_per.nunique() != 1:
        raise ValueError(f"objects have different numbers of cases: {n_per.to_dict()}")
    n = int(n_per.iloc[0])
    x = pred["predicted_mjd"].to_numpy(float).reshape(ids.size, n)
    c = pred["censor_mjd"].to_numpy(float).reshape(ids.size, n)
    truth = pred.groupby("norad_id")["truth_mjd"].first().loc[ids].to_numpy(float)
    start = pred.groupby("norad_id")["start_mjd"].first().loc[ids].to_numpy(float)
    # censoring epoch per object: its latest finite censor epoch, else its latest prediction
    # (NaN when every case is censored without one; no all-NaN reduction, so no warning)
    censor = np.where(np.isfinite(c).any(axis=1), np.max(np.where(np.isfinite(c), c, -np.inf), axis=1),
                      _nanmax_rows(x))
    _check_censoring_reaches_truth(pred, ids, x, censor, truth)
    cp = apply_censoring(x, censor, truth)
    return ids, cp.predicted_mjd, cp.n_censored, truth, start


def _nanmax_rows(x: np.ndarray) -> np.ndarray:
    """``np.nanmax(x, axis=1)`` without the RuntimeWarning for all-NaN rows (NaN there)."""
    nan = np.isnan(x)
    return np.where(nan.all(axis=1), np.nan, np.max(np.where(nan, -np.inf, x), axis=1))


def _check_censoring_reaches_truth(pred: pd.DataFrame, ids, x, censor, truth) -> None:
    """An object with censored cases whose propagation ended before its truth cannot be
    scored: say why -- the space-weather coverage ended (status ``coverage_end``: use a file
    that covers the truth) or the maximum duration was too short."""
    from leonid_core.errors import InputDataError
    from leonid_core.timeutil import mjd_to_iso

    bad = np.isnan(x).any(axis=1) & ~(censor > truth)
    for i in np.flatnonzero(bad):
        nid = int(ids[i])
        status = set(pred.loc[pred["norad_id"] == nid, "status"].astype(str)) if "status" in pred else set()
        end, true = mjd_to_iso(float(censor[i]))[:10], mjd_to_iso(float(truth[i]))[:10]
        if "coverage_end" in status:
            raise InputDataError(
                f"object {nid}: the space weather ends {end}, before the true 300 km crossing {true}: "
                "give a space-weather file that covers the truth (--space-weather-file, or "
                "`leonid spaceweather --download`)")
        raise InputDataError(f"object {nid}: cases still above 300 km at the end of the propagation {end}, "
                             f"before the truth {true}: increase the maximum duration")


def score_predictions(pred: pd.DataFrame, n_boot: int = DEFAULT_N_BOOT) -> tuple[pd.DataFrame, dict]:
    """Per-object scores (DataFrame) and the ensemble summary (dict) of one scenario/dispersion."""
    scenario = str(pred["scenario"].iloc[0])
    dispersion = float(pred["dispersion"].iloc[0])
    ids, x, n_cens, truth, start = prediction_matrix(pred)
    seeds = [stable_seed(int(i), scenario, "bootstrap") for i in ids]
    import dataclasses

    sc = score_objects(x, truth, start, n_boot=n_boot, bootstrap_seeds=seeds)
    sc = dataclasses.replace(sc, n_censored=np.asarray(n_cens, dtype=int))
    table = pd.DataFrame(sc.as_dict())
    table.insert(0, "norad_id", ids.astype(np.int64))
    table.insert(1, "scenario", scenario)
    table.insert(2, "dispersion", dispersion)
    table["remaining_days"] = truth - start
    table["crps_pct"] = 100.0 * table["crps_days"] / table["remaining_days"]
    cb = pred.groupby("norad_id")["cb_m2_per_kg"].first().loc[ids].to_numpy(float)
    table["cb_m2_per_kg"] = cb
    summ = summarise(sc).as_dict()
    ex, ey = calibration_ecdf(sc.rank_percentile)
    counts, edges = percentile_histogram(sc.rank_percentile, bins=10)
    summary = {
        "scenario": scenario,
        "dispersion": dispersion,
        "cases": int(x.shape[1]) - 1,  # dispersed cases; case 0 is the nominal
        "n_cases_total": int(x.shape[1]),
        "n_boot": int(n_boot),
        **summ,
        "calibration_ecdf": {"x": [float(v) for v in ex], "y": [float(v) for v in ey]},
        "percentile_histogram": {"counts": [int(v) for v in counts], "edges": [float(v) for v in edges]},
    }
    return table, summary
