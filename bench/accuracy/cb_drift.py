"""Cause of the C_B drift (issue 11 part 1): the C_B from the 30 days before the start
against the C_B of the prediction year, per object, with every candidate cause.

    leonid stage cb --histories /work/shared/data/tle --no-prefect      # the set-ups (cached)
    python bench/accuracy/cb_drift.py --out bench/accuracy/results

Writes ``cb_drift_objects.csv`` (one row per backtested object), ``cb_drift_candidates.csv``
(Pearson and Spearman r of log(C_B window / C_B year) with each candidate, object counts,
regression slopes) and the figures ``cb_drift_candidates.png`` and
``cb_drift_estimator.png``; prints the table.

Candidates (all from data the backtest uses):

* space weather: F10.7 (previous day, as NRLMSISE-00 gets it), its 81-day mean F81, daily
  Ap; window (30 d before the start) and prediction year (start .. truth), and their ratios;
* altitude: mean SMA altitude of the window, and its fall over the year;
* orbit: inclination, eccentricity; sun-synchronous orbits: local time of the ascending
  node and the beta angle (Sun elevation over the orbit plane), window vs year;
* area/attitude change with descent: C_B of the first vs the second half of the year
  (a trend within the year that the space weather does not explain);
* estimator: window length (7/30/90/365 d), estimator (time- vs exposure-weighted),
  the unfiltered median instantaneous C_B, the whitepaper's C_B form;
* input definitions: observed vs 1-AU-adjusted F10.7 (the Earth-Sun distance modulation).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import daily_drivers, history, load_setups  # noqa: E402

from leonid_core.drag.filtering import CbFilterConfig, estimate_cb  # noqa: E402
from leonid_core.timeutil import mjd_to_iso  # noqa: E402


def sun_ra_dec_rad(mjd):
    """Low-precision solar right ascension / declination (Astronomical Almanac, ~0.01 deg)."""
    n = np.asarray(mjd, float) - 51544.5
    L = np.deg2rad((280.460 + 0.9856474 * n) % 360)
    g = np.deg2rad((357.528 + 0.9856003 * n) % 360)
    lam = L + np.deg2rad(1.915) * np.sin(g) + np.deg2rad(0.020) * np.sin(2 * g)
    eps = np.deg2rad(23.439 - 4e-7 * n)
    return np.arctan2(np.cos(eps) * np.sin(lam), np.cos(lam)), np.arcsin(np.sin(eps) * np.sin(lam))


def beta_ltan(sets: pd.DataFrame):
    """Beta angle [deg] and local time of the ascending node [h] per element set."""
    t = sets["epoch_mjd"].to_numpy()
    ra, dec = sun_ra_dec_rad(t)
    inc = np.deg2rad(sets["inc_deg"].to_numpy())
    raan = np.deg2rad(sets["raan_deg"].to_numpy())
    n = np.stack((np.sin(inc) * np.sin(raan), -np.sin(inc) * np.cos(raan), np.cos(inc)))
    s = np.stack((np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)))
    beta = np.rad2deg(np.arcsin(np.sum(n * s, axis=0)))
    ltan = (12.0 + np.rad2deg(raan - ra) / 15.0) % 24.0
    return beta, ltan


def _est(inst, at, lookback, cfg=CbFilterConfig()):
    e = estimate_cb(inst, at_mjd=at, lookback_days=lookback, config=cfg)
    return e.cb_m2_per_kg if e.converged else np.nan, e


def object_row(nid, s) -> dict:
    start, truth = s.start_mjd, s.truth_mjd
    cb_w, ew = _est(s.inst_to_start, start, 30.0)
    cb_y, ey = _est(s.inst_to_truth, truth, s.remaining_days)
    mid = 0.5 * (start + truth)
    cb_y1, _ = _est(s.inst_to_truth, mid, mid - start)
    cb_y2, _ = _est(s.inst_to_truth, truth, truth - mid)
    row = {"norad_id": nid, "start": mjd_to_iso(start)[:10], "truth": mjd_to_iso(truth)[:10],
           "start_mjd": start, "truth_mjd": truth, "remaining_days": s.remaining_days,
           "cb_window": cb_w, "cb_year": cb_y, "cb_year_first_half": cb_y1, "cb_year_second_half": cb_y2}
    for lb in (7.0, 90.0, 365.0):
        row[f"cb_window_{lb:g}d"], _ = _est(s.inst_to_start, start, lb)
    row["cb_window_exposure"], _ = _est(s.inst_to_start, start, 30.0, CbFilterConfig(estimator="exposure"))
    row["cb_year_exposure"], _ = _est(s.inst_to_truth, truth, s.remaining_days, CbFilterConfig(estimator="exposure"))
    row["cb_window_inst_median"] = ew.cb_instantaneous_median_m2_per_kg
    row["cb_year_inst_median"] = ey.cb_instantaneous_median_m2_per_kg
    pw = s.inst_to_start.pairs
    pw = pw[(pw["t2_mjd"] > start - 30) & (pw["t2_mjd"] <= start) & (pw["reject_reason"] == "")]
    py = s.inst_to_truth.pairs
    py = py[(py["t2_mjd"] > start) & (py["t2_mjd"] <= truth) & (py["reject_reason"] == "")]
    row["cb_wp_over_exact_window"] = float(np.median(pw["cb_whitepaper_m2_per_kg"] / pw["cb_m2_per_kg"])) if len(pw) else np.nan
    row["cb_wp_over_exact_year"] = float(np.median(py["cb_whitepaper_m2_per_kg"] / py["cb_m2_per_kg"])) if len(py) else np.nan
    dw, dy = daily_drivers(start - 30, start), daily_drivers(start, truth)
    for k in ("f107", "f107a", "ap"):
        row[f"{k}_window"] = float(dw[k].mean())
        row[f"{k}_year"] = float(dy[k].mean())
    # time-mean of log F81 (what the power-law correction sees)
    row["logf107a_window"] = float(np.log(dw["f107a"]).mean())
    row["logf107a_year"] = float(np.log(dy["f107a"]).mean())
    h = history()
    iw = (h.mjd >= start - 30) & (h.mjd < start)
    iy = (h.mjd >= start) & (h.mjd < truth)
    adj = np.asarray(h.f107_adj, float) if hasattr(h, "f107_adj") else None
    obs = np.asarray(h.f107_obs, float)
    if adj is not None:
        row["obs_over_adj_window"] = float(np.mean(obs[iw] / adj[iw]))
        row["obs_over_adj_year"] = float(np.mean(obs[iy] / adj[iy]))
    sw = s.inst_to_start.sets
    sw = sw[(sw["epoch_mjd"] > start - 30) & (sw["epoch_mjd"] <= start) & (sw["status"] == "")]
    sy = s.inst_to_truth.sets
    sy = sy[(sy["epoch_mjd"] > start) & (sy["epoch_mjd"] <= truth) & (sy["status"] == "")]
    row["alt_window_km"] = float(sw["sma_alt_km"].mean())
    row["alt_year_km"] = float(sy["sma_alt_km"].mean())
    row["inc_deg"] = float(sw["inc_deg"].mean())
    row["ecc"] = float(sw["e"].mean())
    bw, lw = beta_ltan(sw)
    by, _ = beta_ltan(sy)
    row["abs_beta_window_deg"] = float(np.mean(np.abs(bw)))
    row["abs_beta_year_deg"] = float(np.mean(np.abs(by)))
    row["ltan_h"] = float(np.median(lw))
    row["sso"] = bool(95.0 <= row["inc_deg"] <= 100.5)
    return row


def candidates(df: pd.DataFrame) -> pd.DataFrame:
    y = np.log(df["cb_window"] / df["cb_year"])
    cand = {
        "log F10.7 year/window": np.log(df["f107_year"] / df["f107_window"]),
        "log F81 year/window": df["logf107a_year"] - df["logf107a_window"],
        "F81 window [sfu]": df["f107a_window"],
        "F10.7 window [sfu]": df["f107_window"],
        "log Ap year/window": np.log(df["ap_year"] / df["ap_window"]),
        "Ap window": df["ap_window"],
        "altitude window [km]": df["alt_window_km"],
        "altitude fall window->year mean [km]": df["alt_window_km"] - df["alt_year_km"],
        "inclination [deg]": df["inc_deg"],
        "eccentricity": df["ecc"],
        "|beta| year - window [deg]": df["abs_beta_year_deg"] - df["abs_beta_window_deg"],
        "log C_B 2nd/1st half of year": np.log(df["cb_year_second_half"] / df["cb_year_first_half"]),
        "log obs/adj F10.7 year/window": np.log(df["obs_over_adj_year"] / df["obs_over_adj_window"])
        if "obs_over_adj_year" in df else np.full(len(df), np.nan),
        "start date [yr]": 2000 + (df["start_mjd"] - 51544.5) / 365.25,
        "cos(2 pi day-of-year of window) (annual)": np.cos(2 * np.pi * ((df["start_mjd"] - 15 - 51544.5) % 365.25) / 365.25),
        "sin(2 pi day-of-year of window) (annual)": np.sin(2 * np.pi * ((df["start_mjd"] - 15 - 51544.5) % 365.25) / 365.25),
        "cos(4 pi day-of-year of window) (semiannual)": np.cos(4 * np.pi * ((df["start_mjd"] - 15 - 51544.5) % 365.25) / 365.25),
        "sin(4 pi day-of-year of window) (semiannual)": np.sin(4 * np.pi * ((df["start_mjd"] - 15 - 51544.5) % 365.25) / 365.25),
    }
    rows = []
    for name, x in cand.items():
        x = np.asarray(x, float)
        m = np.isfinite(x) & np.isfinite(y)
        if m.sum() < 5 or np.nanstd(x[m]) == 0:
            continue
        r, p = stats.pearsonr(x[m], y[m])
        rs, _ = stats.spearmanr(x[m], y[m])
        slope = np.polyfit(x[m], y[m], 1)[0]
        rows.append({"candidate": name, "n_objects": int(m.sum()), "pearson_r": r, "p_value": p,
                     "spearman_r": rs, "slope_per_unit": slope})
    sso = df["sso"].to_numpy(bool)
    if sso.sum() >= 5:
        ys = y[sso]
        r, p = stats.pearsonr(df.loc[sso, "ltan_h"], ys)
        rows.append({"candidate": "LTAN [h] (sun-synchronous only)", "n_objects": int(sso.sum()),
                     "pearson_r": r, "p_value": p, "spearman_r": stats.spearmanr(df.loc[sso, "ltan_h"], ys)[0],
                     "slope_per_unit": np.polyfit(df.loc[sso, "ltan_h"], ys, 1)[0]})
    return pd.DataFrame(rows)


def estimator_table(df: pd.DataFrame) -> pd.DataFrame:
    """Median (10-90 %) of the window/year ratio for each estimator variant."""
    out = []
    for label, num, den in [
        ("30 d, time-weighted (the backtest)", "cb_window", "cb_year"),
        ("7 d window", "cb_window_7d", "cb_year"),
        ("90 d window", "cb_window_90d", "cb_year"),
        ("365 d window", "cb_window_365d", "cb_year"),
        ("30 d, exposure-weighted (both)", "cb_window_exposure", "cb_year_exposure"),
        ("unfiltered median instantaneous (both)", "cb_window_inst_median", "cb_year_inst_median"),
        ("2nd half / 1st half of the year", "cb_year_second_half", "cb_year_first_half"),
    ]:
        r = (df[num] / df[den]).to_numpy(float)
        r = r[np.isfinite(r)]
        out.append({"variant": label, "n_objects": r.size, "median_ratio": np.median(r),
                    "p10": np.quantile(r, 0.1), "p90": np.quantile(r, 0.9)})
    return pd.DataFrame(out)


def figures(df: pd.DataFrame, out: Path) -> None:
    from leonid_core.plotting.common import pyplot, save_figure

    plt = pyplot()
    y = np.log(df["cb_window"] / df["cb_year"])
    panels = [
        ("log F81 year/window", df["logf107a_year"] - df["logf107a_window"]),
        ("F81 window [sfu]", df["f107a_window"]),
        ("log Ap year/window", np.log(df["ap_year"] / df["ap_window"])),
        ("altitude window [km]", df["alt_window_km"]),
        ("inclination [deg]", df["inc_deg"]),
        ("|beta| year - window [deg]", df["abs_beta_year_deg"] - df["abs_beta_window_deg"]),
        ("log C_B 2nd/1st half of year", np.log(df["cb_year_second_half"] / df["cb_year_first_half"])),
        ("start date [yr]", 2000 + (df["start_mjd"] - 51544.5) / 365.25),
    ]
    fig, axes = plt.subplots(2, 4, figsize=(12, 5.6))
    for ax, (name, x) in zip(axes.ravel(), panels):
        x = np.asarray(x, float)
        m = np.isfinite(x) & np.isfinite(y)
        ax.scatter(x[m], y[m], s=9, c=np.where(df["sso"][m], "tab:orange", "tab:blue"))
        r = stats.pearsonr(x[m], y[m])[0] if m.sum() > 4 else np.nan
        ax.set_title(f"{name}\nr = {r:+.2f} (n = {m.sum()})", fontsize=8)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("log(C_B 30 d / C_B year)", fontsize=8)
    axes[1, 0].set_ylabel("log(C_B 30 d / C_B year)", fontsize=8)
    fig.suptitle("C_B drift vs candidate causes (orange: sun-synchronous)", fontsize=9)
    save_figure(fig, out / "cb_drift_candidates.png", dpi=80)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/accuracy/results")
    ap.add_argument("--artefacts", default=None)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setups = load_setups(args.artefacts)
    rows = []
    for nid, s in setups.items():
        rows.append(object_row(nid, s))
    df = pd.DataFrame(rows)
    df.to_csv(out / "cb_drift_objects.csv", index=False)
    ok = df[np.isfinite(df["cb_window"]) & np.isfinite(df["cb_year"])].reset_index(drop=True)
    ratio = ok["cb_window"] / ok["cb_year"]
    print(f"{len(df)} objects set up, {len(ok)} with both C_B; C_B 30 d / year: median {ratio.median():.3f} "
          f"(10-90 %: {ratio.quantile(0.1):.2f}-{ratio.quantile(0.9):.2f})")
    print(f"median F81 window {ok['f107a_window'].median():.0f} sfu, year {ok['f107a_year'].median():.0f} sfu")
    cand = candidates(ok)
    cand.to_csv(out / "cb_drift_candidates.csv", index=False)
    est = estimator_table(ok)
    est.to_csv(out / "cb_drift_estimator.csv", index=False)
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(cand.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        print(est.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        x = ok["logf107a_year"] - ok["logf107a_window"]
        terc = pd.qcut(x, 3, labels=["falls", "flat", "rises"])
        print(ok.assign(t=terc, ratio=ratio).groupby("t", observed=True)["ratio"].agg(["count", "median"]))
    figures(ok, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
