"""Table 2 out of sample for the seed and the solar-corrected C_B methods, with the
dispersion sweeps that choose d (issue 11 parts 2, 4 and the final numbers).

    python bench/accuracy/fit_correction.py --out bench/accuracy/results   # fold coefficients
    python bench/accuracy/table2_oos.py --out bench/accuracy/results [--scenarios perfect,historical]

Every object of the solar-corrected method is predicted with coefficients fitted WITHOUT it:
``kfold`` = the 5-fold-by-object fit of correction_fit.json (all 90 objects), ``time`` = the
by-time fold (fitted on the objects that decayed before the split date, scored on those after).

Perfect and historical scenarios: the d sweep is evaluated from ONE batched propagation per
object of a grid of drag scales s (the dispersion is a constant per-case scale on rho*C_B, so
every case's crossing is a smooth monotone function T(s) of its scale); each d's Sobol cases
(leonid_core.backtest.dispersion.sample_cases, exactly as the backtest draws them) are read off
T(s) by monotone (PCHIP) interpolation in ln s. ``--check N`` compares this with the direct
run_cases path on N objects and prints the largest difference. The predictive scenario is
propagated directly (per-case space weather) at the listed d values.

Outputs: ``table2_oos.json`` (per method / fold / scenario: the sweep and the CvM-optimal d),
``table2_oos_<method>_<scenario>_<d>.parquet`` predictions at the chosen d, and a printed table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import PchipInterpolator

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import history, load_setups, observed_sw  # noqa: E402

from leonid_core.backtest.dispersion import sample_cases  # noqa: E402
from leonid_core.backtest.predict import (  # noqa: E402
    DEFAULT_MAX_DURATION_FACTOR,
    PREDICTION_COLUMNS,
    ObjectExcluded,
    cb_for_scenario,
    predict_object,
)
from leonid_core.backtest.report import score_predictions  # noqa: E402
from leonid_core.drag.solar_correction import SolarDensityCorrection  # noqa: E402
from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate  # noqa: E402
from leonid_core.io.msfc_files import default_archive  # noqa: E402
from leonid_core.timeutil import mjd_to_datetime64  # noqa: E402

SWEEP = {"perfect": [0.0, 0.02, 0.04, 0.05, 0.06, 0.08, 0.1, 0.15, 0.2],
         "historical": [0.0, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5],
         "predictive": [0.1, 0.25, 0.4]}
N_CASES = 20
GRID = np.exp(np.linspace(np.log(1 / 1.65), np.log(1.65), 21))  # covers d <= 0.6
#: the C_B window before the start [days] of the historical / predictive scenarios (the backtest's 30)
LOOKBACK_DAYS = 30.0


def grid_crossings(setup, scenario, correction):
    """Crossing epochs (MJD; NaN censored) of the scale grid, the C_B used and the censor epoch."""
    cb = cb_for_scenario(setup, scenario, LOOKBACK_DAYS, correction, observed_sw() if correction else None)
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    res = propagate(setup.elements, setup.start_mjd, cb.cb_m2_per_kg, HistoricalSpaceWeather(history()),
                    scale=GRID, max_days=DEFAULT_MAX_DURATION_FACTOR * setup.remaining_days,
                    stop_at_coverage_end=True, density_factor=correction)
    t = np.where(res.status == STATUS_DEORBITED, res.deorbit_mjd, np.nan)
    return t, cb, float(np.nanmax(res.final_mjd))


def cases_from_grid(setup, scenario, d, t_grid, cb, censor_mjd, grid=None) -> pd.DataFrame:
    """The backtest's Sobol cases of d read off one object's grid crossings ``t_grid`` (MJD at the
    scales ``grid``, default :data:`GRID`). A per-object constant factor m on C_B is the same as
    the grid ``GRID / m`` (the drag scales rho * C_B, so T(s) at C_B m is T(s m) at C_B)."""
    cases = sample_cases(setup.norad_id, scenario, N_CASES, d)
    s = np.asarray(cases.scale, float)
    grid = GRID if grid is None else np.asarray(grid, float)
    ok = np.isfinite(t_grid)
    if ok.sum() < 4:
        raise ObjectExcluded(setup.norad_id, "scale grid: fewer than 4 crossings")
    lg, life = np.log(grid[ok]), np.log(t_grid[ok] - setup.start_mjd)
    pred = setup.start_mjd + np.exp(PchipInterpolator(lg, life, extrapolate=False)(np.log(s)))
    # scales below the smallest grid scale that crossed: censored (no crossing observed there)
    cens = ~np.isfinite(pred)
    n = s.size
    return pd.DataFrame({
        "norad_id": np.full(n, setup.norad_id, np.int64), "scenario": scenario, "dispersion": float(d),
        "case": np.arange(n, dtype=np.int64), "scale": s, "flux_k": cases.flux_k,
        "predicted_epoch": mjd_to_datetime64(np.where(cens, np.nan, pred)),
        "predicted_mjd": np.where(cens, np.nan, pred), "status": np.where(cens, "max_duration", "deorbited"),
        "censor_mjd": np.where(cens, censor_mjd, np.nan), "truth_epoch": mjd_to_datetime64(np.full(n, setup.truth_mjd)),
        "truth_mjd": setup.truth_mjd, "start_epoch": mjd_to_datetime64(np.full(n, setup.start_mjd)),
        "start_mjd": setup.start_mjd, "cb_m2_per_kg": cb.cb_m2_per_kg, "cb_sigma_m2_per_kg": cb.cb_sigma_m2_per_kg,
        "cb_lookback_days": float(cb.lookback_days) if cb.lookback_days is not None else np.nan,
    })[PREDICTION_COLUMNS]


def predictive_sweep(setup, correction, ds, n_cases):
    """The predictive cases of every d in ``ds`` from ONE batched propagation: the Sobol flux
    multiples k are the same for every d (only the scales differ), so the forecast source, the
    causal C_B and the propagation are shared; each case is propagated exactly as
    predict_object does (per-case steps, the same space weather) -> {d: predictions}."""
    from leonid_core.backtest.predict import scenario_space_weather
    from leonid_core.spaceweather.known_at_start import known_at_start_source

    cases = [sample_cases(setup.norad_id, "predictive", n_cases, d) for d in ds]
    for c in cases[1:]:
        assert np.array_equal(c.flux_k, cases[0].flux_k)
    try:
        sw = scenario_space_weather("predictive", history(), setup.start_mjd, cases[0].flux_k, default_archive(),
                                    SOLAR_FORECAST, FLUCTUATIONS, SEAM)
    except ValueError as exc:
        raise ObjectExcluded(setup.norad_id, str(exc)) from None
    known = known_at_start_source(history(), sw, setup.start_mjd)
    cb = cb_for_scenario(setup, "predictive", LOOKBACK_DAYS, correction, observed_sw() if correction else None,
                         known_at_start=known)
    n = cases[0].n_cases
    # trajectory j * n + i is case i of d_j: its k is flux_k[i] of sw (the case index), its scale d_j's
    res = propagate(setup.elements, setup.start_mjd, cb.cb_m2_per_kg, sw, scale=np.concatenate([c.scale for c in cases]),
                case=np.tile(np.arange(n), len(ds)), max_days=DEFAULT_MAX_DURATION_FACTOR * setup.remaining_days,
                stop_at_coverage_end=True, density_factor=correction)
    out = {}
    for j, (d, c) in enumerate(zip(ds, cases)):
        sl = slice(j * n, (j + 1) * n)
        dep = res.status[sl] == STATUS_DEORBITED
        pm = np.where(dep, res.deorbit_mjd[sl], np.nan)
        out[d] = pd.DataFrame({
            "norad_id": np.full(n, setup.norad_id, np.int64), "scenario": "predictive", "dispersion": float(d),
            "case": np.arange(n, dtype=np.int64), "scale": c.scale, "flux_k": c.flux_k,
            "predicted_epoch": mjd_to_datetime64(pm), "predicted_mjd": pm, "status": res.status[sl].astype(str),
            "censor_mjd": np.where(dep, np.nan, res.final_mjd[sl]),
            "truth_epoch": mjd_to_datetime64(np.full(n, setup.truth_mjd)), "truth_mjd": setup.truth_mjd,
            "start_epoch": mjd_to_datetime64(np.full(n, setup.start_mjd)), "start_mjd": setup.start_mjd,
            "cb_m2_per_kg": cb.cb_m2_per_kg, "cb_sigma_m2_per_kg": cb.cb_sigma_m2_per_kg,
            "cb_lookback_days": float(cb.lookback_days) if cb.lookback_days is not None else np.nan,
        })[PREDICTION_COLUMNS]
    return out


def summary_row(pred: pd.DataFrame) -> dict:
    _, s = score_predictions(pred)
    keep = ("n_objects", "median_crps_days", "median_crps_pct", "p90_crps_days", "median_error_days", "cvm")
    return {"dispersion": float(pred["dispersion"].iloc[0]), **{k: s[k] for k in keep}}


def run_method(setups, method, coef_for, scenarios, out, log, tag):
    """Sweeps for one method ('seed' or a fold variant of solar-corrected) over its objects."""
    res = {}
    for scenario in scenarios:
        t0 = time.perf_counter()
        preds = {d: [] for d in SWEEP[scenario]}
        excluded = []
        for nid, s in setups.items():
            corr = None if method == "seed" else SolarDensityCorrection.from_coefficients(coef_for[nid])
            try:
                if scenario == "predictive":
                    for d, p in predictive_sweep(s, corr, SWEEP[scenario],
                                                 100 if args_cases is None else args_cases).items():
                        preds[d].append(p)
                else:
                    t, cb, cmjd = grid_crossings(s, scenario, corr)
                    for d in SWEEP[scenario]:
                        preds[d].append(cases_from_grid(s, scenario, d, t, cb, cmjd))
            except ObjectExcluded as exc:
                excluded.append({"norad_id": nid, "reason": exc.reason})
        sweep = []
        for d, lst in preds.items():
            if lst:
                pr = pd.concat(lst, ignore_index=True)
                sweep.append(summary_row(pr))
                pr.to_parquet(out / f"table2_oos_{tag}_{scenario}_{d:g}.parquet")
        best = min(sweep, key=lambda r: (r["cvm"], r["dispersion"]))
        res[scenario] = {"sweep": sweep, "chosen": best, "excluded": excluded,
                         "compute_s": time.perf_counter() - t0}
        log(f"{tag:>22} {scenario:<11} d*={100 * best['dispersion']:>4.0f}% n={best['n_objects']:>3} "
            f"CRPS {best['median_crps_days']:5.1f} d ({best['median_crps_pct']:4.1f}%) "
            f"err {best['median_error_days']:+6.1f} d CvM {best['cvm']:.3f}  [{time.perf_counter() - t0:.0f} s]")
        for r in sweep:
            log(f"{'':>34} d={100 * r['dispersion']:>3.0f}%: CRPS {r['median_crps_days']:5.1f} d "
                f"({r['median_crps_pct']:4.1f}%) err {r['median_error_days']:+6.1f} CvM {r['cvm']:.3f}")
    return res


args_cases = None
SOLAR_FORECAST = "default"
FLUCTUATIONS = "none"
SEAM = None  # the forecast's join to the last observed days (None: solar_forecast.DEFAULT_SEAM)


def check(setups, n, log):
    """Grid interpolation against the direct run_cases path (historical, d = 0.3)."""
    worst = 0.0
    for nid in list(setups)[:n]:
        s = setups[nid]
        t, cb, cmjd = grid_crossings(s, "historical", None)
        a = cases_from_grid(s, "historical", 0.3, t, cb, cmjd)["predicted_mjd"].to_numpy()
        b = predict_object(s, "historical", 0.3, N_CASES, history(), cb_method="seed").predictions["predicted_mjd"].to_numpy()
        worst = max(worst, float(np.nanmax(np.abs(a - b))))
    log(f"grid interpolation vs direct propagation, {n} objects x {N_CASES + 1} cases: max |diff| {worst:.4f} d")
    return worst


def main(argv=None) -> int:
    global args_cases
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/accuracy/results")
    ap.add_argument("--fit", default=None, help="correction_fit.json (default OUT/correction_fit.json)")
    ap.add_argument("--scenarios", default="perfect,historical,predictive")
    ap.add_argument("--methods", default="seed,kfold,time")
    ap.add_argument("--terms", default="F81")
    ap.add_argument("--predictive-cases", type=int, default=40)
    ap.add_argument("--check", type=int, default=0)
    ap.add_argument("--norad-ids", default=None)
    ap.add_argument("--every", type=int, default=1, help="only every N-th object (sorted by NORAD id): a subset")
    ap.add_argument("--predictive-d", default=None, help="comma list of d for the predictive scenario")
    ap.add_argument("--solar-forecast", default="default", help="predictive scenario's solar-cycle forecast")
    ap.add_argument("--fluctuations", default="none", help="predictive driver fluctuations: bootstrap | none")
    ap.add_argument("--seam", default=None, choices=("observed-window", "level"),
                    help="the predictive forecast's join to the last observed days (default: the library's)")
    args = ap.parse_args(argv)
    args_cases = args.predictive_cases
    global SOLAR_FORECAST, FLUCTUATIONS, SEAM
    SOLAR_FORECAST = args.solar_forecast
    FLUCTUATIONS = args.fluctuations
    SEAM = args.seam
    if args.predictive_d:
        SWEEP["predictive"] = [float(x) for x in args.predictive_d.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    logf = open(out / "table2_oos.log", "a")

    def log(msg):
        print(msg, flush=True)
        logf.write(msg + "\n")
        logf.flush()

    fit = json.loads(Path(args.fit or out / "correction_fit.json").read_text())["fits"][args.terms]
    ids = [int(x) for x in args.norad_ids.split(",")] if args.norad_ids else None
    setups = load_setups(None, ids)
    setups = {k: v for k, v in setups.items() if str(k) in fit["kfold_coefficients"]}
    setups = {k: setups[k] for k in sorted(setups)[:: args.every]}
    log(f"{len(setups)} objects; terms {args.terms}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    if args.check:
        check(setups, args.check, log)
    scenarios = args.scenarios.split(",")
    result_path = out / "table2_oos.json"
    result = json.loads(result_path.read_text()) if result_path.exists() else {}
    for m in args.methods.split(","):
        if m == "seed":
            result.setdefault("seed", {}).update(run_method(setups, "seed", None, scenarios, out, log, "seed"))
        elif m == "kfold":
            coef = {int(k): v for k, v in fit["kfold_coefficients"].items()}
            result.setdefault("solar-corrected kfold", {}).update(
                run_method(setups, "solar", coef, scenarios, out, log, "solar-kfold"))
        elif m == "time":
            tf = fit["time_folds"][1]  # the median split
            sub = {k: v for k, v in setups.items() if k in set(tf["test_ids"])}
            coef = {k: tf["coefficients"] for k in sub}
            r = run_method(sub, "solar", coef, scenarios, out, log, f"solar-time{tf['split']}")
            result.setdefault(f"solar-corrected time {tf['split']}", {}).update(r)
            # the seed method on the same test objects: its predictions do not depend on the fold
            for sc in scenarios:
                rows = []
                for d in SWEEP[sc]:
                    f = out / f"table2_oos_seed_{sc}_{d:g}.parquet"
                    if f.exists():
                        pr = pd.read_parquet(f)
                        rows.append(summary_row(pr[pr["norad_id"].isin(sub)]))
                if rows:
                    best = min(rows, key=lambda r: (r["cvm"], r["dispersion"]))
                    result.setdefault(f"seed time {tf['split']}", {})[sc] = {"sweep": rows, "chosen": best}
                    log(f"{'seed-time' + tf['split']:>22} {sc:<11} d*={100 * best['dispersion']:>4.0f}% "
                        f"n={best['n_objects']:>3} CRPS {best['median_crps_days']:5.1f} d ({best['median_crps_pct']:4.1f}%) "
                        f"err {best['median_error_days']:+6.1f} d CvM {best['cvm']:.3f}")
        result_path.write_text(json.dumps(result, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
