"""The solar-cycle forecast methods scored side by side (issue 11 part 3): RMSE, bias and 5-95 %
coverage of the 13-month smoothed F10.7 by lead, overall and per cycle, and the mean forecast
F10.7 over 2023-2024 from the issues of 2022-2023 against what was observed.

    python bench/solar_forecast_scores.py --out OUT                      # scores msfc, anchored, analog
    python bench/solar_forecast_scores.py --out OUT --methods msfc,analog --reuse   # tables only

The scores are those of ``leonid solar-forecast --score OUT --method NAME`` (every issue made at
its publication date, as the backtest would have had it): this script runs that command for each
method (unless ``--reuse``) and reads its ``NAME_forecast_scores*.csv/parquet``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

LEADS = (0, 3, 6, 12, 18, 24, 36, 60)
CYCLE_LEADS = (3, 6, 12, 18, 24)


def mean_2023_2024(table: pd.DataFrame) -> dict:
    """Mean 50 % forecast and observed smoothed F10.7 [sfu] over the forecast rows (lead >= 1) of
    2023-01..2024-12 of the issues of 2022-01..2023-12, and the coverage of those rows."""
    im = table["issue_month"].to_numpy().astype("datetime64[M]")
    mo = table["month"].to_numpy().astype("datetime64[M]")
    sel = ((im >= np.datetime64("2022-01")) & (im <= np.datetime64("2023-12")) & (mo >= np.datetime64("2023-01"))
           & (mo <= np.datetime64("2024-12")) & (table["lead_months"].to_numpy() >= 1))
    s = table[sel]
    return {"issues": int(s["issue"].nunique()), "rows": int(len(s)), "forecast_sfu": float(s["f107_p50"].mean()),
            "observed_sfu": float(s["observed_sfu"].mean()), "coverage_5_95": float(s["inside_5_95"].mean())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="folder of the score files")
    ap.add_argument("--methods", default="msfc,anchored,analog")
    ap.add_argument("--reuse", action="store_true", help="read existing score files instead of scoring")
    args = ap.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    out = Path(args.out)
    if not args.reuse:
        from flows.cli import main as leonid

        if leonid(["solar-forecast", "--score", str(out), "--method", ",".join(methods)]) != 0:
            return 1
    by_lead = {m: pd.read_csv(out / f"{m}_forecast_scores_by_lead.csv").set_index("lead_months") for m in methods}
    by_cycle = {m: pd.read_csv(out / f"{m}_forecast_scores_by_cycle.csv") for m in methods}
    tables = {m: pd.read_parquet(out / f"{m}_forecast_scores.parquet") for m in methods}
    names = " / ".join(methods)
    print(f"| lead [months] | rows | RMSE {names} [sfu] | ratio {methods[-1]}/{methods[0]} | bias {names} | "
          f"5-95 % coverage {names} |")
    print("|---|---|---|---|---|---|")
    for lead in LEADS:
        r = [by_lead[m].loc[lead] for m in methods]
        print(f"| {lead} | {int(r[0]['n_rows'])} | {' / '.join(f'{x.rmse_sfu:.1f}' for x in r)} | "
              f"{r[-1].rmse_sfu / r[0].rmse_sfu:.3f} | {' / '.join(f'{x.mean_error_sfu:+.1f}' for x in r)} | "
              f"{' / '.join(f'{x.calibration_5_95:.2f}' for x in r)} |")
    for m in methods:
        t = tables[m]
        one12 = t[(t["lead_months"] >= 1) & (t["lead_months"] <= 12)]
        print(f"{m}: coverage over all leads {t['inside_5_95'].mean():.3f}, leads 1-12 {one12['inside_5_95'].mean():.3f}")
    print()
    print(f"| cycle | lead | rows | RMSE {names} | ratio | bias {names} | coverage {names} |")
    print("|---|---|---|---|---|---|---|")
    for c in (23, 24, 25):
        for lead in CYCLE_LEADS:
            r = [by_cycle[m][(by_cycle[m]["cycle"] == c) & (by_cycle[m]["lead_months"] == lead)].iloc[0] for m in methods]
            print(f"| {c} | {lead} | {int(r[0]['n_rows'])} | {' / '.join(f'{x.rmse_sfu:.1f}' for x in r)} | "
                  f"{r[-1].rmse_sfu / r[0].rmse_sfu:.2f} | {' / '.join(f'{x.mean_error_sfu:+.1f}' for x in r)} | "
                  f"{' / '.join(f'{x.calibration_5_95:.2f}' for x in r)} |")
    print()
    for m in methods:
        s = mean_2023_2024(tables[m])
        print(f"{m}: issues of 2022-2023 ({s['issues']}), forecast months of 2023-2024 ({s['rows']} rows): mean "
              f"forecast {s['forecast_sfu']:.1f} sfu, observed {s['observed_sfu']:.1f} sfu, "
              f"coverage {s['coverage_5_95']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
