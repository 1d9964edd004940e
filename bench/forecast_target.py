"""Score an operational forecast against reality (issue 13's target).

    leonid forecast --histories DIR --at 2024-01-01 --out OUT      # the forecast
    python bench/forecast_target.py --forecast OUT/forecast.json --histories DIR

For every forecast object with a ground truth (the persistent 300 km crossing of the mean
SMA altitude in its full history, :func:`leonid_core.backtest.truth.find_truth`) after the
forecast date: remaining life = truth - date, error = p50 - truth, and whether the truth
lies inside the forecast's p05..p95 (an open p95, "beyond the horizon", counts as inside
when truth >= p05). Prints the median |p50 - truth| as a fraction of the remaining life
(target <= 10 %) and the share of truths inside p05..p95 (target >= 85 %), and writes
OUT/target.json with the per-object rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def truths(histories: Path, norad_ids) -> dict[int, float]:
    from leonid_core.backtest.truth import decay_date_to_mjd, find_truth
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.tle_store import resolve_histories_dir

    entries, index, _ = resolve_histories_dir(histories, norad_ids=norad_ids)
    decay = index.set_index("norad_id")["decay_date"]
    out = {}
    for e in entries:
        df, _ = parse_history_file(e.path, e.fmt, expected_norad_id=e.norad_id)
        dd = decay.get(e.norad_id)
        try:
            out[e.norad_id] = find_truth(df["epoch_mjd"].to_numpy(float), df["sma_alt_km"].to_numpy(float),
                                         None if dd is None or dd != dd else float(decay_date_to_mjd(dd)),
                                         label=f"NORAD {e.norad_id}").truth_mjd
        except ValueError as exc:
            print(f"no truth for {e.norad_id}: {exc}", file=sys.stderr)
    return out


def score(forecast: dict, truth_mjd: dict[int, float]) -> dict:
    at = float(forecast["at_mjd"])
    rows = []
    for f in forecast["forecasts"]:
        nid = int(f["norad_id"])
        t = truth_mjd.get(nid)
        if t is None or t <= at:
            continue
        q = f["deorbit_quantiles_mjd"]
        p05, p50, p95 = q["p05"], q["p50"], q["p95"]
        inside = p05 is not None and t >= p05 and (p95 is None or t <= p95)
        rows.append({"norad_id": nid, "truth_mjd": t, "remaining_days": t - at,
                     "p50_error_days": None if p50 is None else p50 - t,
                     "rel_abs_error": np.inf if p50 is None else abs(p50 - t) / (t - at), "inside_p05_p95": inside})
    rel = np.array([r["rel_abs_error"] for r in rows])
    inside = np.array([r["inside_p05_p95"] for r in rows])
    err = np.array([r["p50_error_days"] for r in rows if r["p50_error_days"] is not None], float)
    return {"at": forecast["at"], "n_forecast": len(forecast["forecasts"]), "n_scored": len(rows),
            "median_rel_abs_error": float(np.median(rel)) if rows else None,
            "share_inside_p05_p95": float(inside.mean()) if rows else None,
            "median_error_days": float(np.median(err)) if err.size else None,
            "median_remaining_days": float(np.median([r["remaining_days"] for r in rows])) if rows else None,
            "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--forecast", required=True, help="forecast.json of leonid forecast --out")
    ap.add_argument("--histories", required=True, help="the histories directory the forecast used")
    a = ap.parse_args(argv)
    fc = json.loads(Path(a.forecast).read_text())
    s = score(fc, truths(Path(a.histories), [f["norad_id"] for f in fc["forecasts"]]))
    (Path(a.forecast).parent / "target.json").write_text(json.dumps(s, indent=2) + "\n")
    print(f"forecast at {s['at']}: {s['n_forecast']} objects forecast, {s['n_scored']} with a true crossing after it "
          f"(median remaining life {s['median_remaining_days']:.0f} d)")
    print(f"median |p50 - truth| / remaining life = {100 * s['median_rel_abs_error']:.1f} % (target <= 10 %)")
    print(f"truths inside p05..p95 = {100 * s['share_inside_p05_p95']:.1f} % (target >= 85 %)")
    print(f"median p50 - truth = {s['median_error_days']:+.1f} d (positive: came down earlier than the median)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
