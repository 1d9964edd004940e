"""Fit the solar-activity + season density correction on the shared objects, out of sample.

    python bench/accuracy/fit_correction.py --out bench/accuracy/results

Per backtested object (the backtest's own cb set-ups, see common.py): y = ln(C_B 30 d before
the start / C_B of the prediction year), both with NRLMSISE-00 alone, and the design-term
differences dphi (leonid_core.drag.correction_fit). Fits, for the term sets "F81 only" and
"F81 + annual + semiannual":

* all objects (the defaults in leonid_core.drag.solar_correction come from this fit);
* 5-fold by object (every object's coefficients fitted without it);
* by time (train on objects that decayed before a split date, test on those after);

and reports, out of sample, the median and median absolute residual log ratio. The
first-order residual is checked against the exact corrected C_B ratio (corrected pair
tables through estimate_cb) for every object. Writes ``correction_fit.json`` (all
coefficients, per-object fold coefficients, metrics) and ``correction_fit.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load_setups, observed_sw  # noqa: E402

from leonid_core.drag.correction_fit import delta_terms, fit_coefficients, object_folds, time_folds  # noqa: E402
from leonid_core.drag.filtering import estimate_cb  # noqa: E402
from leonid_core.drag.solar_correction import SolarDensityCorrection, corrected_pairs  # noqa: E402
from leonid_core.timeutil import mjd_to_iso  # noqa: E402

TERM_SETS = {"F81": (0,), "F81+season": (0, 1, 2, 3, 4)}
LOOKBACK = 30.0


def cb_pair(s, corr=None):
    sw = observed_sw()
    a = s.inst_to_start if corr is None else corrected_pairs(s.inst_to_start, corr, sw)
    b = s.inst_to_truth if corr is None else corrected_pairs(s.inst_to_truth, corr, sw)
    w = estimate_cb(a, at_mjd=s.start_mjd, lookback_days=LOOKBACK)
    y = estimate_cb(b, at_mjd=s.truth_mjd, lookback_days=s.remaining_days)
    return (w.cb_m2_per_kg if w.converged else np.nan), (y.cb_m2_per_kg if y.converged else np.nan)


def stats(res: np.ndarray) -> dict:
    r = res[np.isfinite(res)]
    return {"n": int(r.size), "median_log_ratio": float(np.median(r)), "median_abs_log_ratio": float(np.median(np.abs(r))),
            "rms_log_ratio": float(np.sqrt(np.mean(r**2))), "median_ratio": float(np.exp(np.median(r))),
            "p10_ratio": float(np.exp(np.quantile(r, 0.1))), "p90_ratio": float(np.exp(np.quantile(r, 0.9)))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/accuracy/results")
    ap.add_argument("--artefacts", default=None)
    ap.add_argument("--folds", type=int, default=5)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setups = load_setups(args.artefacts)
    sw = observed_sw()
    rows, dphi = [], []
    for nid, s in setups.items():
        cw, cy = cb_pair(s)
        rows.append({"norad_id": nid, "start_mjd": s.start_mjd, "truth_mjd": s.truth_mjd, "cb_window": cw, "cb_year": cy})
        dphi.append(delta_terms(s.start_mjd, s.truth_mjd, LOOKBACK, sw))
    df = pd.DataFrame(rows)
    dphi = np.array(dphi)
    y = np.log(df["cb_window"] / df["cb_year"]).to_numpy()
    ok = np.isfinite(y)
    df, dphi, y = df[ok].reset_index(drop=True), dphi[ok], y[ok]
    ids = df["norad_id"].to_numpy()
    n = len(df)
    result = {"n_objects": n, "lookback_days": LOOKBACK, "seed": stats(y), "term_order": ["beta", "a1", "b1", "a2", "b2"],
              "fits": {}}
    fold = object_folds(n, args.folds)
    truth_sorted = np.sort(df["truth_mjd"])
    splits = [truth_sorted[int(q * n)] for q in (0.33, 0.5, 0.67)]
    for name, terms in TERM_SETS.items():
        th_all = fit_coefficients(dphi, y, terms)
        res_k = np.empty(n)
        per_obj = {}
        for k in range(args.folds):
            tr, te = np.flatnonzero(fold != k), np.flatnonzero(fold == k)
            th = fit_coefficients(dphi[tr], y[tr], terms)
            res_k[te] = y[te] - dphi[te] @ th
            per_obj.update({int(ids[i]): th.tolist() for i in te})
        tfolds = []
        for f in time_folds(df["truth_mjd"], df["start_mjd"], splits):
            th = fit_coefficients(dphi[f["train"]], y[f["train"]], terms)
            te = f["test"]
            tfolds.append({"split": mjd_to_iso(f["split_mjd"])[:10], "n_train": int(f["train"].size),
                           "n_test": int(te.size), "n_test_strict": int(f["test_strict"].size),
                           "coefficients": th.tolist(), "seed": stats(y[te]), "corrected": stats(y[te] - dphi[te] @ th),
                           "test_ids": [int(i) for i in ids[te]]})
        # exact check of the all-data fit
        corr = SolarDensityCorrection.from_coefficients(th_all)
        exact = np.array([np.log(np.divide(*cb_pair(setups[int(i)], corr))) for i in ids])
        lin = y - dphi @ th_all
        result["fits"][name] = {
            "coefficients_all": th_all.tolist(), "in_sample_linear": stats(lin), "in_sample_exact": stats(exact),
            "linear_vs_exact_max_abs": float(np.nanmax(np.abs(lin - exact))),
            "kfold": stats(res_k), "kfold_coefficients": per_obj, "time_folds": tfolds,
        }
        print(f"{name}: coefficients (all {n}) {np.round(th_all, 4).tolist()}")
        print(f"  seed           {result['seed']}")
        print(f"  in-sample      {result['fits'][name]['in_sample_exact']} (linear vs exact max |d| "
              f"{result['fits'][name]['linear_vs_exact_max_abs']:.4f})")
        print(f"  5-fold object  {result['fits'][name]['kfold']}")
        for t in tfolds:
            print(f"  time {t['split']}: train {t['n_train']}, test {t['n_test']} (strict {t['n_test_strict']}): "
                  f"seed median |ln r| {t['seed']['median_abs_log_ratio']:.3f} -> {t['corrected']['median_abs_log_ratio']:.3f}, "
                  f"median ln r {t['seed']['median_log_ratio']:+.3f} -> {t['corrected']['median_log_ratio']:+.3f}, "
                  f"coef {np.round(t['coefficients'], 3).tolist()}")
        df[f"log_ratio_{name}_kfold"] = res_k
    df["log_ratio_seed"] = y
    df.to_csv(out / "correction_fit_objects.csv", index=False)
    (out / "correction_fit.json").write_text(json.dumps(result, indent=1))
    figure(df, dphi, out)
    return 0


def figure(df, dphi, out: Path) -> None:
    from leonid_core.plotting.common import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    x = dphi[:, 0]  # <-ln F81>_window - <-ln F81>_year = ln(F81 year / F81 window)
    doy = ((df["start_mjd"] - 15 - 51544.5) % 365.25).to_numpy()
    for ax, col, title in ((axes[0], "log_ratio_seed", "seed (NRLMSISE-00)"),
                           (axes[1], "log_ratio_F81_kfold", "F81 power law, 5-fold out of sample")):
        ax.scatter(x, df[col], s=9)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xlabel("ln(F81 year / F81 window)", fontsize=8)
        ax.set_ylabel("ln(C_B 30 d / C_B year)", fontsize=8)
        ax.set_title(f"{title}: median |ln r| {np.median(np.abs(df[col])):.3f}", fontsize=8)
    axes[2].scatter(doy, df["log_ratio_seed"], s=9, label="seed")
    axes[2].scatter(doy, df["log_ratio_F81_kfold"], s=9, label="F81 (OOS)")
    axes[2].scatter(doy, df["log_ratio_F81+season_kfold"], s=9, label="F81 + season (OOS)")
    axes[2].set_xlabel("day of year of the 30-day window (mid)", fontsize=8)
    axes[2].legend(fontsize=7)
    axes[2].axhline(0, color="0.6", lw=0.6)
    for ax in axes:
        ax.tick_params(labelsize=7)
    save_figure(fig, out / "correction_fit.png", dpi=80)


if __name__ == "__main__":
    raise SystemExit(main())
