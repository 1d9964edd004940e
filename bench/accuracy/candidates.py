"""Candidate density-correction forms and C_B estimators for the historical scenario, out of
sample (issue 11 part 3): which physically motivated terms still explain the C_B drift once the
F81 power law is in?

    python bench/accuracy/candidates.py --out bench/accuracy/results

Per backtested object (the backtest's own cb set-ups, common.py): y = ln(C_B 30 d before the
start / C_B of the prediction year), NRLMSISE-00 alone, and the window-minus-year time means of
the candidate terms of ln f (the density multiplier; first order, as
leonid_core.drag.correction_fit):

* ``F81``   -ln(clip(F81, 130, 225) / 150)   -- the production term (over-response to the
  81-day mean flux);
* ``daily`` -ln(F10.7_prev / F81)             -- the model's response to the day-to-day flux
  departure from its 81-day mean (F10.7's day-to-day variability is a poor proxy of the EUV
  that heats the thermosphere, the reason JB2008 replaced it by S10/M10/Y10);
* ``ap``    -ln((Ap + 5) / 15)                -- geomagnetic heating;
* ``season`` cos/sin of the annual and semiannual phase (the fixed MSIS climatology);

For every term set: the residual ln ratio 5-fold by object and by time (train on objects that
decayed before the split date, test on those after), median and median |.|, and Pearson r of
the F81-corrected residual with each remaining term. Writes ``candidates.json``; prints a table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import drift_folds, drift_rows, load_setups, observed_sw  # noqa: E402


LOOKBACK = 30.0
TERMS = ("F81", "daily", "ap", "a1", "b1", "a2", "b2")
SETS = {"F81": ("F81",), "F81+daily": ("F81", "daily"), "F81+ap": ("F81", "ap"),
        "F81+daily+ap": ("F81", "daily", "ap"), "F81+season": ("F81", "a1", "b1", "a2", "b2"),
        "daily": ("daily",)}


def term_means(t0: float, t1: float) -> np.ndarray:
    t = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / 0.25)) + 1))
    d = observed_sw().msis_inputs(t)
    ph = 2 * np.pi * (t - 51544.5) / 365.25
    cols = [-np.log(np.clip(d.f107a, 130, 225) / 150.0), -np.log(d.f107 / d.f107a), -np.log((d.ap[:, 0] + 5) / 15.0),
            np.cos(ph), np.sin(ph), np.cos(2 * ph), np.sin(2 * ph)]
    return np.array([c.mean() for c in cols])


def fit_ls(X, y):
    return np.linalg.lstsq(X, y, rcond=None)[0]


def fit_lad(X, y, iters: int = 200):
    """Least absolute deviations (median regression) by iteratively reweighted least squares:
    centres the MEDIAN residual, the statistic the median-error target is about."""
    th = fit_ls(X, y)
    for _ in range(iters):
        w = 1.0 / np.maximum(np.abs(y - X @ th), 1e-4)
        new = np.linalg.lstsq(X * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
        if np.allclose(new, th, atol=1e-7):
            break
        th = new
    return th


fit = fit_ls


def stats(r):
    r = r[np.isfinite(r)]
    return {"n": int(r.size), "median": float(np.median(r)), "median_abs": float(np.median(np.abs(r))),
            "rms": float(np.sqrt(np.mean(r**2)))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/accuracy/results")
    args = ap.parse_args(argv)
    out = Path(args.out)
    setups = load_setups()
    df = drift_rows(setups, LOOKBACK, lambda s: dict(zip(
        TERMS, term_means(s.start_mjd - LOOKBACK, s.start_mjd) - term_means(s.start_mjd, s.truth_mjd))))
    n = len(df)
    y, fold, split, tf = drift_folds(df)
    res = {"n_objects": n, "seed": stats(y), "time_split_truth_mjd": split, "sets": {}}
    print(f"{n} objects; seed: median ln r {np.median(y):+.3f}, median |ln r| {np.median(np.abs(y)):.3f}")
    global fit
    for (name, terms), fitter in [(kv, f) for f in (fit_ls, fit_lad) for kv in SETS.items()]:
        fit = fitter
        name = f"{name} {'LS' if fitter is fit_ls else 'LAD'}"
        X = df[list(terms)].to_numpy()
        th_all = fit(X, y)
        rk = np.empty(n)
        for k in range(5):
            tr, te = fold != k, fold == k
            rk[te] = y[te] - X[te] @ fit(X[tr], y[tr])
        th_t = fit(X[tf["train"]], y[tf["train"]])
        rt = y[tf["test"]] - X[tf["test"]] @ th_t
        res["sets"][name] = {"terms": terms, "coef_all": th_all.tolist(), "kfold": stats(rk),
                             "time_coef": th_t.tolist(), "time": stats(rt), "seed_time": stats(y[tf["test"]])}
        print(f"{name:>18}: coef {np.round(th_all, 3).tolist()}  5-fold median {np.median(rk):+.3f} |.| "
              f"{np.median(np.abs(rk)):.3f}; by time ({len(tf['train'])}/{len(tf['test'])}) coef "
              f"{np.round(th_t, 3).tolist()} median {np.median(rt):+.3f} |.| {np.median(np.abs(rt)):.3f} "
              f"(seed {np.median(np.abs(y[tf['test']])):.3f})")
    r81 = y - df[["F81"]].to_numpy() @ fit_ls(df[["F81"]].to_numpy(), y)
    res["r_residual_after_F81"] = {t: float(np.corrcoef(r81, df[t])[0, 1]) for t in TERMS[1:]}
    print("r(residual after F81, term):", {k: round(v, 2) for k, v in res["r_residual_after_F81"].items()})
    (out / "candidates.json").write_text(json.dumps(res, indent=1))
    df.to_csv(out / "candidates_objects.csv", index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
