"""A physically shaped alternative to the F81 power law: the real thermosphere responds to the
81-day mean flux with a FRACTION of NRLMSISE-00's own response (issue 11 part 3, first order).

    python bench/accuracy/response_form.py --out bench/accuracy/results

If NRLMSISE-00's exospheric-temperature response to F81 is too steep by a factor, the density
error is that fraction of the model's own density response at the object's altitude:

    ln(rho_true / rho_model) = -kappa * S(h, F81),  S(h, F) = ln rho_MSIS(h, F) - ln rho_MSIS(h, 150 sfu)

(rho_MSIS: the mean over latitude, longitude and local time at the date's season, daily F10.7 =
F81, Ap 15). Unlike the power law (one exponent for all altitudes) the correction then grows with
altitude, as the density's sensitivity to temperature does (scale-height effect), and saturates
the way the model's response does. The per-object terms are the window-minus-year time means of
-S along the object's mean-SMA altitude (its element sets); y as in candidates.py. Fits kappa out
of sample (5-fold by object, by time) beside the power law's beta and prints both.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import drift_folds, drift_rows, load_setups, observed_sw  # noqa: E402


ALT = np.arange(250.0, 701.0, 25.0)
F = np.arange(60.0, 301.0, 10.0)


def response_table(mjd: float) -> np.ndarray:
    """S(h, F) [ln units] on ALT x F at the season of ``mjd`` (lat/lon/local-time mean)."""
    import pymsis

    lat = np.linspace(-80, 80, 9)
    lon = np.linspace(0, 330, 12)  # at a fixed UT, longitude sweeps the local time
    date = np.datetime64("2000-01-01T12:00") + np.timedelta64(int((mjd - 51544.5) * 86400), "s")
    out = np.empty((ALT.size, F.size))
    for j, f in enumerate(F):
        d = pymsis.calculate(np.array([date]), lon, lat, ALT, f107s=[f], f107as=[f], aps=[[15.0] * 7], version=0)
        out[:, j] = np.log(d[0, :, :, :, 0].mean(axis=(0, 1)))
    return out - out[:, [int(np.argmin(np.abs(F - 150.0)))]]


def term_mean(t0, t1, sets, tables):
    t = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / 0.25)) + 1))
    h = np.interp(t, sets["epoch_mjd"].to_numpy(), sets["sma_alt_km"].to_numpy())
    f = observed_sw().msis_inputs(t).f107a
    q = np.clip(((t - 51544.5) % 365.25) / 365.25 * 4, 0, 3.999).astype(int)  # season table (quarters)
    vals = np.empty(t.size)
    for k in range(4):
        m = q == k
        if m.any():
            from scipy.interpolate import RegularGridInterpolator

            g = RegularGridInterpolator((ALT, F), tables[k], bounds_error=False, fill_value=None)
            vals[m] = g(np.column_stack((np.clip(h[m], ALT[0], ALT[-1]), np.clip(f[m], F[0], F[-1]))))
    power = -np.log(np.clip(f, 130, 225) / 150.0)
    return -vals.mean(), power.mean()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/accuracy/results")
    args = ap.parse_args(argv)
    tables = [response_table(51544.5 + 365.25 * (k + 0.5) / 4) for k in range(4)]

    def terms(s):
        sw_, pw = term_mean(s.start_mjd - 30.0, s.start_mjd, s.inst_to_start.sets, tables)
        sy, py = term_mean(s.start_mjd, s.truth_mjd, s.inst_to_truth.sets, tables)
        return {"S": sw_ - sy, "F81": pw - py}

    df = drift_rows(load_setups(), 30.0, terms)
    n = len(df)
    y, fold, split, tf = drift_folds(df)
    res = {"n_objects": n, "S_at_450km_per_ln_F": float(np.polyfit(np.log(F), tables[0][ALT.tolist().index(450.0)], 1)[0])}
    for term in ("F81", "S"):
        x = df[term].to_numpy()
        c_all = float(x @ y / (x @ x))
        rk = np.empty(n)
        for k in range(5):
            tr, te = fold != k, fold == k
            rk[te] = y[te] - x[te] * (x[tr] @ y[tr] / (x[tr] @ x[tr]))
        tr, te = tf["train"], tf["test"]
        c_t = float(x[tr] @ y[tr] / (x[tr] @ x[tr]))
        rt = y[te] - x[te] * c_t
        res[term] = {"coef_all": c_all, "kfold_median": float(np.median(rk)), "kfold_median_abs": float(np.median(np.abs(rk))),
                     "time_coef": c_t, "time_median": float(np.median(rt)), "time_median_abs": float(np.median(np.abs(rt)))}
        print(f"{term:>4}: coef {c_all:.3f}; 5-fold median {np.median(rk):+.3f} |.| {np.median(np.abs(rk)):.3f}; "
              f"by time coef {c_t:.3f} median {np.median(rt):+.3f} |.| {np.median(np.abs(rt)):.3f}")
    print(f"NRLMSISE-00 d ln rho / d ln F81 at 450 km (season 1): {res['S_at_450km_per_ln_F']:.2f}; "
          f"at 300 / 600 km: {np.polyfit(np.log(F), tables[0][2], 1)[0]:.2f} / {np.polyfit(np.log(F), tables[0][14], 1)[0]:.2f}")
    (Path(args.out) / "response_form.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
