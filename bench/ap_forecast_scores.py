"""MSFC's geomagnetic Ap forecast scored against the record, beside two causal alternatives.

    python bench/ap_forecast_scores.py [--out DIR]

The forecast space weather takes Ap from the MSFC issue's 50 % curve (joined to the observed
81-day mean; :mod:`leonid_core.spaceweather.solar_forecast`). Here every row of every issue in
the archive (13-month smoothed Ap at 5 / 50 / 95 %) is compared with the observed 13-month
smoothed Ap of its month (monthly means of the observed daily Ap, the standard smoothing
:func:`leonid_core.spaceweather.climatology.smooth13`), by lead = row month - issue month, as
the F10.7 scores (:mod:`leonid_core.spaceweather.forecast_scoring`). Beside MSFC's 50 % curve:

* ``persistence``: the mean Ap of the last 12 complete months observed at the issue's
  publication (:func:`leonid_core.spaceweather.msfc.publication_mjd`), for every lead;
* ``combination``: the equal-weight mean of the two (Bates-Granger, as the analog F10.7
  forecast: two forecasts with different errors; no fitted weight).

Both use only months completely observed at the publication date. Printed: RMSE and bias
(forecast - observed) by lead 0..36 months, MSFC's 5-95 % coverage, and the 12-month scores by
solar cycle of the issue month (:func:`leonid_core.spaceweather.forecast_scoring.solar_cycle_of`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

LEADS = (0, 3, 6, 12, 18, 24, 36)
PERSISTENCE_MONTHS = 12


def ap_rows(archive, history) -> pd.DataFrame:
    from leonid_core.spaceweather.climatology import monthly_means, smooth13
    from leonid_core.spaceweather.forecast_scoring import solar_cycle_of
    from leonid_core.spaceweather.msfc import publication_mjd
    from leonid_core.timeutil import datetime64_to_mjd

    dates = np.asarray(history.dates, "datetime64[D]")
    ap = np.asarray(history.ap_daily, float)
    ok = np.asarray(history.observed, bool) & np.isfinite(ap)
    mm = monthly_means(dates[ok], ap[ok])
    mon = np.asarray(mm.months, "datetime64[M]")
    val = np.asarray(mm.mean_sfu, float)  # monthly mean Ap (the helper's field name is generic)
    months, smoothed = smooth13(mon, val)
    mon_end = datetime64_to_mjd((mon + 1).astype("datetime64[D]"))
    out = []
    for iss in archive:
        at = publication_mjd(iss.issue_month)
        known = mon_end <= at
        if known.sum() < PERSISTENCE_MONTHS:
            continue
        pers = float(np.mean(val[known][-PERSISTENCE_MONTHS:]))
        pos = (iss.months - months[0]).astype(int)
        inside = (pos >= 0) & (pos < months.size)
        o = np.full(iss.months.size, np.nan)
        o[inside] = smoothed[pos[inside]]
        have = np.isfinite(o)
        out.append(pd.DataFrame({
            "issue": iss.name, "issue_month": np.repeat(iss.issue_month, have.sum()),
            "lead_months": iss.lead_months()[have], "observed": o[have], "msfc": iss.ap_p50[have],
            "ap_p5": iss.ap_p5[have], "ap_p95": iss.ap_p95[have], "persistence": pers}))
    df = pd.concat(out, ignore_index=True)
    df["combination"] = 0.5 * (df["msfc"] + df["persistence"])
    df["cycle"] = solar_cycle_of(df["issue_month"].to_numpy())
    return df


def summary(g: pd.DataFrame) -> pd.Series:
    r = {"n_rows": len(g), "observed_mean": g["observed"].mean()}
    for c in ("msfc", "persistence", "combination"):
        e = g[c] - g["observed"]
        r[f"rmse_{c}"] = float(np.sqrt(np.mean(e ** 2)))
        r[f"bias_{c}"] = float(np.mean(e))
    r["msfc_coverage_5_95"] = float(np.mean((g["ap_p5"] <= g["observed"]) & (g["observed"] <= g["ap_p95"])))
    return pd.Series(r)


def main(argv=None) -> int:
    from leonid_core.io.msfc_files import default_archive
    from tasks.backtest_tasks import _history, space_weather_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    df = ap_rows(default_archive(), _history(space_weather_params(None)["space_weather_file"]))
    by_lead = df[df["lead_months"].isin(LEADS)].groupby("lead_months").apply(summary, include_groups=False)
    by_cycle = df[df["lead_months"] == 12].groupby("cycle").apply(summary, include_groups=False)
    pd.set_option("display.width", 250)
    print(f"{df['issue'].nunique()} issues; 13-month smoothed Ap, forecast - observed")
    print(by_lead.round(2).to_string())
    print("12-month lead by solar cycle:")
    print(by_cycle.round(2).to_string())
    if a.out:
        Path(a.out).mkdir(parents=True, exist_ok=True)
        by_lead.reset_index().to_csv(Path(a.out) / "ap_forecast_scores_by_lead.csv", index=False)
        by_cycle.reset_index().to_csv(Path(a.out) / "ap_forecast_scores_12m_by_cycle.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
