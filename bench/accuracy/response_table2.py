"""Table 2 out of sample for the response-fraction density correction
(leonid_core.drag.response_correction) beside the seed and the F81 power law (issue 11).

    python bench/accuracy/response_table2.py fit --out bench/accuracy/results
    python bench/accuracy/response_table2.py sweep --scenarios perfect --variants kfold,time --out DIR
    python bench/accuracy/response_table2.py sweep --scenarios predictive --methods seed,power-kfold,response-kfold \
        --predictive-d 0.1,0.25,0.4,0.5,0.6 --part 0/2 --out DIR
    python bench/accuracy/response_table2.py merge --dirs DIR/part0,DIR/part1 --out DIR

``fit``: kappa at first order, as the power law's beta (fit_correction.py): y = ln(C_B 30 d /
C_B year) (seed method, the backtest's own cb artefacts) regressed without intercept on the
window-minus-year time mean of -S(h, F81) along each object's mean SMA altitude
(leonid_core.drag.correction_fit.mean_response_term); on all objects (the default kappa), 5-fold
by object (every object's kappa fitted without it) and by time (train on the objects that decayed
before the median truth date, test on the later ones: common.drift_folds, the folds of
candidates.py / response_form.py). Writes ``response_fit.json`` with the residual statistics of
both forms.

``sweep``: perfect / historical from one batched propagation per object over the drag-scale grid
(table2_oos.grid_crossings / cases_from_grid: the backtest's own Sobol cases per d), predictive
with every d of an object in one batched propagation (table2_oos.predictive_sweep: the default
solar-cycle forecast, the C_B as known at the start). Variants / methods: ``response-kfold``
(kappa fitted without the object), ``response-time`` (the by-time fold's kappa on its test
objects), ``power-kfold`` (the power law's 5-fold betas of correction_fit.json),
``power-refit-kfold`` / ``power-refit-time`` (the power law's beta of response_fit.json: the same
folds and set-ups as kappa), ``seed``; ``power-refit-time-train`` / ``response-time-train``: the
by-time coefficient on the fold's training objects (for corrections learned on them, hist_variants.py).
Writes ``table2_oos_<tag>_<scenario>_<d>.parquet`` (read by table2_collect.py), for perfect /
historical ``grid_<tag>_<scenario>.parquet`` (each object's crossing epoch at every grid scale) and a
log line per sweep; ``--part i/n`` runs every n-th object only (2 processes on 2 cores), ``merge`` joins them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import table2_oos  # noqa: E402
from common import drift_folds, drift_rows, load_setups, observed_sw  # noqa: E402
from table2_oos import SWEEP, cases_from_grid, grid_crossings, predictive_sweep, summary_row  # noqa: E402

from leonid_core.backtest.predict import ObjectExcluded  # noqa: E402
from leonid_core.drag.correction_fit import fit_kappa, mean_response_term, mean_terms  # noqa: E402
from leonid_core.drag.response_correction import ResponseDensityCorrection  # noqa: E402
from leonid_core.drag.solar_correction import SolarDensityCorrection  # noqa: E402

TAGS = {"response-kfold": "response-kfold", "response-time": "response-time", "power-kfold": "solar-kfold",
        "power-refit-kfold": "power-refit-kfold", "power-refit-time": "power-refit-time", "seed": "seed",
        "power-refit-time-train": "power-refit-time-train", "response-time-train": "response-time-train"}


def fit(out: Path) -> dict:
    sw = observed_sw()

    def terms(s):
        w = mean_response_term(s.start_mjd - 30.0, s.start_mjd, s.inst_to_start.sets, sw)
        yr = mean_response_term(s.start_mjd, s.truth_mjd, s.inst_to_truth.sets, sw)
        pw = mean_terms(s.start_mjd - 30.0, s.start_mjd, sw)[0] - mean_terms(s.start_mjd, s.truth_mjd, sw)[0]
        return {"S": w - yr, "F81": pw}

    df = drift_rows(load_setups(), 30.0, terms)
    y, fold, split, tf = drift_folds(df)
    n = len(df)
    res = {"n_objects": n, "time_split_mjd": split, "n_train_time": int(tf["train"].size),
           "time_test_ids": [int(v) for v in df["norad_id"].to_numpy()[tf["test"]]],
           "seed": {"median": float(np.median(y)), "median_abs": float(np.median(np.abs(y))),
                    "time_median": float(np.median(y[tf["test"]])),
                    "time_median_abs": float(np.median(np.abs(y[tf["test"]])))}}
    for term in ("S", "F81"):
        x = df[term].to_numpy()
        ck = np.empty(n)
        for k in range(fold.max() + 1):
            ck[fold == k] = fit_kappa(x[fold != k], y[fold != k])
        ct = fit_kappa(x[tf["train"]], y[tf["train"]])
        rk, rt = y - ck * x, y[tf["test"]] - ct * x[tf["test"]]
        res[term] = {"coef_all": fit_kappa(x, y), "coef_kfold_range": [float(ck.min()), float(ck.max())],
                     "coef_kfold": {int(i): float(c) for i, c in zip(df["norad_id"], ck)}, "coef_time": ct,
                     "kfold_median": float(np.median(rk)), "kfold_median_abs": float(np.median(np.abs(rk))),
                     "time_median": float(np.median(rt)), "time_median_abs": float(np.median(np.abs(rt)))}
        r = res[term]
        print(f"{term:>4}: all {r['coef_all']:.3f}, 5-fold {ck.min():.3f}..{ck.max():.3f}: residual median "
              f"{r['kfold_median']:+.3f} |.| {r['kfold_median_abs']:.3f}; by time (train {tf['train'].size}) "
              f"{ct:.3f}: {r['time_median']:+.3f} |.| {r['time_median_abs']:.3f}")
    print(f"seed: median {res['seed']['median']:+.3f} |.| {res['seed']['median_abs']:.3f}; the {tf['test'].size} later: "
          f"{res['seed']['time_median']:+.3f} |.| {res['seed']['time_median_abs']:.3f}  ({n} objects)")
    (out / "response_fit.json").write_text(json.dumps(res, indent=1))
    return res


def corrections(method: str, setups: dict, out: Path, fit_path: Path | None) -> dict:
    """{norad_id: correction or None} of a method / variant, every one fitted without its object."""
    if method == "seed":
        return {nid: None for nid in setups}
    if method == "power-kfold":
        f = json.loads(Path(fit_path or out / "correction_fit.json").read_text())["fits"]["F81"]["kfold_coefficients"]
        return {nid: SolarDensityCorrection.from_coefficients(f[str(nid)]) for nid in setups if str(nid) in f}
    r = json.loads((out / "response_fit.json").read_text())
    if method == "power-refit-kfold":  # the F81 power law with the same folds / set-ups as kappa
        b = {int(i): v for i, v in r["F81"]["coef_kfold"].items()}
        return {nid: SolarDensityCorrection.from_coefficients((b[nid], 0, 0, 0, 0)) for nid in setups if nid in b}
    if method == "power-refit-time":
        c = SolarDensityCorrection.from_coefficients((r["F81"]["coef_time"], 0, 0, 0, 0))
        return {nid: c for nid in setups if nid in set(r["time_test_ids"])}
    if method == "response-kfold":
        k = {int(i): v for i, v in r["S"]["coef_kfold"].items()}
        return {nid: ResponseDensityCorrection(k[nid]) for nid in setups if nid in k}
    if method == "response-time":
        return {nid: ResponseDensityCorrection(r["S"]["coef_time"]) for nid in setups if nid in set(r["time_test_ids"])}
    # the by-time fold's coefficient on its TRAINING objects: what a correction learned on them sees there
    if method == "power-refit-time-train":
        c = SolarDensityCorrection.from_coefficients((r["F81"]["coef_time"], 0, 0, 0, 0))
        return {nid: c for nid in setups if nid not in set(r["time_test_ids"])}
    if method == "response-time-train":
        return {nid: ResponseDensityCorrection(r["S"]["coef_time"]) for nid in setups if nid not in set(r["time_test_ids"])}
    raise SystemExit(f"unknown method {method!r}")


def sweep(args) -> None:
    out = Path(args.out)
    part, nparts = (int(v) for v in args.part.split("/"))
    dest = out / f"part{part}" if nparts > 1 else out
    dest.mkdir(parents=True, exist_ok=True)
    setups = load_setups()
    setups = {k: setups[k] for k in sorted(setups)[part::nparts]}
    if args.predictive_d:
        SWEEP["predictive"] = [float(v) for v in args.predictive_d.split(",")]
    table2_oos.SOLAR_FORECAST = args.solar_forecast
    table2_oos.LOOKBACK_DAYS = float(args.lookback_days)
    suffix = "" if args.lookback_days == 30.0 else f"-L{args.lookback_days:g}"
    log = open(out / "response_table2.log", "a")
    for method in args.methods.split(","):
        corr = corrections(method, setups, Path(args.fit_dir or args.out), args.fit)
        tag = TAGS[method] + suffix
        for scenario in args.scenarios.split(","):
            t0, cpu0 = time.perf_counter(), time.process_time()
            preds = {d: [] for d in SWEEP[scenario]}
            grids = []
            excluded = []
            for nid, c in corr.items():
                try:
                    if scenario == "predictive":
                        for d, p in predictive_sweep(setups[nid], c, SWEEP[scenario], args.cases).items():
                            preds[d].append(p)
                    else:
                        t, cb, cmjd = grid_crossings(setups[nid], scenario, c)
                        grids.append(pd.DataFrame({"norad_id": nid, "scale": table2_oos.GRID, "crossing_mjd": t,
                                                   "censor_mjd": cmjd, "cb_m2_per_kg": cb.cb_m2_per_kg,
                                                   "start_mjd": setups[nid].start_mjd,
                                                   "truth_mjd": setups[nid].truth_mjd}))
                        for d in SWEEP[scenario]:
                            preds[d].append(cases_from_grid(setups[nid], scenario, d, t, cb, cmjd))
                except ObjectExcluded as exc:
                    excluded.append((nid, exc.reason))
            lines = [f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} {tag} {scenario} part {args.part}: "
                     f"{len(corr) - len(excluded)} objects, {len(excluded)} excluded {excluded} "
                     f"[{time.perf_counter() - t0:.0f} s wall, {time.process_time() - cpu0:.0f} s CPU]"]
            if grids:  # the scale grid's crossings: any per-object constant C_B factor is read off them
                pd.concat(grids, ignore_index=True).to_parquet(dest / f"grid_{tag}_{scenario}.parquet")
            for d, lst in preds.items():
                if lst:
                    pr = pd.concat(lst, ignore_index=True)
                    pr.to_parquet(dest / f"table2_oos_{tag}_{scenario}_{d:g}.parquet")
                    r = summary_row(pr)
                    lines.append(f"    d={100 * d:>3.0f}%: CRPS {r['median_crps_days']:5.1f} d ({r['median_crps_pct']:4.1f}%) "
                                 f"err {r['median_error_days']:+6.1f} CvM {r['cvm']:.3f} n={r['n_objects']}")
            print("\n".join(lines), flush=True)
            log.write("\n".join(lines) + "\n")
            log.flush()


def merge(args) -> None:
    dirs = [Path(d) for d in args.dirs.split(",")]
    for name in sorted({f.name for d in dirs for f in d.glob("grid_*.parquet")}):
        parts = [pd.read_parquet(d / name) for d in dirs if (d / name).exists()]
        if len(parts) != len(dirs):
            raise SystemExit(f"{name}: in {len(parts)} of {len(dirs)} parts")
        pd.concat(parts, ignore_index=True).sort_values(["norad_id", "scale"], kind="stable").to_parquet(Path(args.out) / name)
    names = sorted({f.name for d in dirs for f in d.glob("table2_oos_*.parquet")})
    for name in names:
        parts = [pd.read_parquet(d / name) for d in dirs if (d / name).exists()]
        if len(parts) != len(dirs):
            raise SystemExit(f"{name}: in {len(parts)} of {len(dirs)} parts")
        pr = pd.concat(parts, ignore_index=True).sort_values(["norad_id", "case"], kind="stable")
        pr.to_parquet(Path(args.out) / name)
        r = summary_row(pr)
        print(f"{name}: n={r['n_objects']} CRPS {r['median_crps_days']:.1f} d ({r['median_crps_pct']:.1f}%) "
              f"err {r['median_error_days']:+.1f} CvM {r['cvm']:.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("fit")
    f.add_argument("--out", default="bench/accuracy/results")
    s = sub.add_parser("sweep")
    s.add_argument("--out", required=True)
    s.add_argument("--fit-dir", default="bench/accuracy/results", help="folder of response_fit.json")
    s.add_argument("--fit", default="bench/accuracy/results/correction_fit.json", help="the power law's folds")
    s.add_argument("--scenarios", default="historical")
    s.add_argument("--methods", default="response-kfold")
    s.add_argument("--predictive-d", default=None)
    s.add_argument("--cases", type=int, default=20, help="predictive dispersed cases (+ the nominal)")
    s.add_argument("--solar-forecast", default="default")
    s.add_argument("--part", default="0/1")
    s.add_argument("--lookback-days", type=float, default=30.0,
                   help="C_B window before the start (historical / predictive); tags get -L<days> if not 30")
    m = sub.add_parser("merge")
    m.add_argument("--dirs", required=True)
    m.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.cmd == "fit":
        fit(Path(args.out))
    elif args.cmd == "sweep":
        sweep(args)
    else:
        merge(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
