"""Per-object predictive CRPS of two ``table2_oos.py --solar-forecast`` runs on the same objects.

    python bench/accuracy/compare_solar_forecasts.py --dirs ANCHORED_OUT,ANALOG_OUT --names anchored,analog \
        --csv bench/accuracy/results/solar_default/per_object_crps.csv

Reads ``table2_oos_<method>_predictive_<d>.parquet`` of each run, scores every object with the
backtest's scoring (``score_predictions``) and prints, per C_B method and d, on how many objects the
second forecast's CRPS is lower and the median CRPS [% of the remaining life] of each.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from leonid_core.backtest.report import score_predictions


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dirs", required=True, help="two table2_oos.py output folders, comma-separated")
    ap.add_argument("--names", required=True, help="their solar-forecast names, comma-separated")
    ap.add_argument("--csv", default=None, help="write the per-object table here")
    args = ap.parse_args(argv)
    dirs, names = args.dirs.split(","), args.names.split(",")
    if len(dirs) != 2 or len(names) != 2:
        raise SystemExit("give exactly two --dirs and two --names")
    rows = []
    for folder, name in zip(dirs, names):
        files = sorted(Path(folder).glob("table2_oos_*_predictive_*.parquet"))
        if not files:
            raise SystemExit(f"{folder}: no table2_oos_*_predictive_*.parquet")
        for f in files:
            cb_method, d = f.stem[len("table2_oos_"):].split("_predictive_")
            pred = pd.read_parquet(f)
            t, _ = score_predictions(pred)
            t = t[["norad_id", "crps_days", "crps_pct"]].copy()
            t["forecast"], t["cb_method"], t["d"] = name, cb_method, float(d)
            rows.append(t)
    df = pd.concat(rows, ignore_index=True)
    if args.csv:
        df.to_csv(args.csv, index=False)
    w = df.pivot_table(index=["cb_method", "d", "norad_id"], columns="forecast", values="crps_pct")
    a, b = names
    for (cb, d), g in w.groupby(level=[0, 1]):
        g = g.dropna()
        print(f"{cb} d={d:g}: {b} lower on {(g[b] < g[a]).sum()}/{len(g)} objects; median CRPS % "
              f"{a} {g[a].median():.1f}, {b} {g[b].median():.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
