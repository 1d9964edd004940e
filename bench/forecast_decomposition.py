"""Decompose the operational forecast's error at a date (issue 13's target, a diagnostic).

    python bench/forecast_decomposition.py --histories ../shared/data/tle --at 2024-01-01 --out OUT

For every object ``leonid forecast --histories DIR --at DATE`` would forecast (latest element set
at most 30 days old, above 300 km, >= 3 element sets) that has a ground truth after the date
(:func:`leonid_core.backtest.truth.find_truth`, as bench/forecast_target.py), the forecast is
rebuilt from the library's own pieces (``lifetime_forecast.cb_from_element_sets``,
``lifetime_forecast.forecast_source``, ``dispersion.sample_cases``, ``propagator.propagate``)
with one factor changed at a time:

* space weather after the date: ``observed`` (the observed history -- PERFECT solar knowledge,
  a diagnostic only, never a forecast), ``msfc`` (the MSFC issue as published), ``default``
  (the project's default solar-cycle forecast);
* the C_B window: all element sets up to the date, or the 30 / 90 / 180 days before it;
* the C_B method: ``seed`` (NRLMSISE-00) or ``solar-corrected``;
* the C_B set-up's space weather: as the forecast builds it (see
  ``lifetime_forecast.cb_from_element_sets``).

Every combination is propagated as the nominal case (scale 1, k 0); the combinations named by
``--dispersed`` also with ``--cases`` dispersed cases at ``--dispersion`` (the forecast's
default 50 / 0.25 here), for the p05..p95 coverage. Printed: per combination the number of
objects scored, the median |p50 - truth| / remaining life (target <= 10 %), the median
p50 - truth [d] (positive = predicted too late), and for the dispersed ones the share of truths
inside p05..p95 (target >= 85 %); the same by remaining-life bin. Rows go to OUT/decomposition.json
and OUT/decomposition_rows.parquet. The truth definition is checked too: truth method per object
and the days from the 300 km crossing to the SATCAT decay date.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SW_CHOICES = ("observed", "msfc", "default")
WINDOWS = ("all", "30", "90", "180")
METHODS = ("seed", "solar-corrected")
MAX_TLE_AGE_DAYS = 30.0  # AgeThresholds.max_tle_age_days
BINS = ((0, 180), (180, 365), (365, 1e9))


def _parse_combo(s: str) -> tuple[str, str, str]:
    sw, win, method = s.split("/")
    if sw not in SW_CHOICES or win not in WINDOWS or method not in METHODS:
        raise argparse.ArgumentTypeError(f"bad combination {s!r}: SW/WINDOW/METHOD with SW in {SW_CHOICES}, "
                                         f"WINDOW in {WINDOWS}, METHOD in {METHODS}")
    return sw, win, method


def object_rows(nid, table, truth_mjd, at_mjd, history, observed, archive, args, combos_dispersed):
    """All combinations for one object -> list of row dicts (or a skip reason string)."""
    from leonid_core.backtest.dispersion import sample_cases
    from leonid_core.backtest.setup import mean_elements_from_row
    from leonid_core.drag.filtering import estimate_cb
    from leonid_core.drag.estimation import instantaneous_cb, recompute_pairs
    from leonid_core.spaceweather.known_at_start import CENTRED_REACH_DAYS, known_at_start_source
    from leonid_core.drag.solar_correction import corrected_pairs, correction_for
    from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate
    from leonid_core.operations import lifetime_forecast as lf

    t = table[table["epoch_mjd"] <= at_mjd].sort_values("epoch_mjd")
    if len(t) < 3:
        return "fewer than 3 element sets"
    row = t.iloc[-1]
    start = float(row["epoch_mjd"])
    if at_mjd - start > MAX_TLE_AGE_DAYS:
        return f"latest element set {at_mjd - start:.0f} d old"
    if float(row["sma_alt_km"]) < 300.0:
        return "below 300 km"
    t_obs = lf.last_observed_mjd(history, at_mjd)
    el = mean_elements_from_row(row)
    cases = sample_cases(nid, "predictive", args.cases, args.dispersion)
    sources = {"observed": observed}
    for m in ("msfc", "default"):
        if m in args.sw:
            sources[m] = lf.forecast_source(m, start, cases.flux_k, archive, history)[0]
    t_cb = t[t["epoch_mjd"] <= t_obs]
    inst = instantaneous_cb(t_cb["line1"], t_cb["line2"], observed, epoch_mjd=t_cb["epoch_mjd"].to_numpy(float),
                            object_id=str(nid))
    cb_end = float(t_cb["epoch_mjd"].iloc[-1])
    cbs = {}  # (sw, window, method) -> (estimate, correction)
    for sw in args.sw:
        if sw == "observed":  # perfect knowledge: the observed record (centred F81) for the C_B pairs too
            cb_sw, inst_sw = observed, inst
        else:  # as leonid forecast: the pairs' drivers as known at the start (observed, then this forecast)
            cb_sw = known_at_start_source(history, sources[sw], start)
            inst_sw = recompute_pairs(inst, cb_sw, np.floor(start) - CENTRED_REACH_DAYS - 1.0)
        for method in args.methods:
            corr = correction_for(method)
            im = inst_sw if corr is None else corrected_pairs(inst_sw, corr, cb_sw)
            for win in args.windows:
                c = estimate_cb(im, at_mjd=cb_end, lookback_days=None if win == "all" else float(win))
                if c.converged:
                    cbs[(sw, win, method)] = (c, corr)
                elif (win, method) == ("all", "seed"):
                    return f"C_B did not converge: {c.reason}"
    horizon_obs = float(observed.coverage_mjd[1]) - start
    rows = []
    life = truth_mjd - at_mjd
    # the solar flux each source gives over the object's true remaining life (nominal, daily)
    tt = np.arange(start, min(truth_mjd, float(observed.coverage_mjd[1]) - 1.0), 1.0)
    f81 = {sw: float(np.mean(src.msis_inputs(tt).f107a)) for sw, src in sources.items()}
    for (sw, win, method), (cb, corr) in cbs.items():
        disp = (sw, win, method) in combos_dispersed
        n = cases.n_cases if disp else 1
        kw = dict(scale=cases.scale[:n], case=np.arange(n), density_factor=corr)
        if sw == "observed":
            kw |= dict(max_days=horizon_obs, stop_at_coverage_end=True)
        else:
            kw |= dict(max_days=26 * 365.25)
        res = propagate(el, start, cb.cb_m2_per_kg, sources[sw], **kw)
        d = np.where(res.status == STATUS_DEORBITED, res.deorbit_mjd, np.nan)
        fin = np.where(np.isfinite(d), d, np.inf)
        r = {"norad_id": nid, "sw": sw, "window": win, "method": method, "dispersed": disp,
             "cb_m2_per_kg": cb.cb_m2_per_kg, "truth_mjd": truth_mjd, "remaining_days": life,
             "start_mjd": start, "nominal_mjd": d[0], "f107a_mean_sfu": f81[sw],
             "f107a_observed_mean_sfu": f81["observed"]}
        if disp:
            q05, q50, q95 = np.quantile(fin, (0.05, 0.5, 0.95))
            r |= {"p05_mjd": q05, "p50_mjd": q50, "p95_mjd": q95,
                  "inside": bool(np.isfinite(q05) and truth_mjd >= q05 and truth_mjd <= q95)}
        rows.append(r)
    return rows


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (sw, win, method, disp), g in df.groupby(["sw", "window", "method", "dispersed"], sort=False):
        for lo, hi in ((0, 1e9),) + BINS:
            gg = g[(g["remaining_days"] >= lo) & (g["remaining_days"] < hi)]
            if gg.empty:
                continue
            p50 = gg["p50_mjd"] if disp else gg["nominal_mjd"]
            err = (p50 - gg["truth_mjd"]).to_numpy(float)
            rel = np.where(np.isfinite(err), np.abs(err) / gg["remaining_days"].to_numpy(float), np.inf)
            out.append({"sw": sw, "window": win, "method": method, "dispersed": disp,
                        "life_bin": "all" if hi == 1e9 and lo == 0 else f"{lo:g}-{hi:g} d" if hi < 1e9 else f">{lo:g} d",
                        "n": len(gg), "median_rel_abs_error": float(np.median(rel)),
                        "median_error_days": float(np.nanmedian(np.where(np.isfinite(err), err, np.nan))),
                        "n_beyond": int((~np.isfinite(err)).sum()),
                        "inside_p05_p95": float(gg["inside"].mean()) if disp else None,
                        "median_cb_m2_per_kg": float(gg["cb_m2_per_kg"].median()),
                        "median_f107a_ratio": float((gg["f107a_mean_sfu"] / gg["f107a_observed_mean_sfu"]).median())})
    return pd.DataFrame(out)


def main(argv=None) -> int:
    from bench.forecast_target import truths
    from leonid_core.backtest.truth import decay_date_to_mjd
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.io.tle_store import resolve_histories_dir
    from leonid_core.spaceweather.history import HistoricalSpaceWeather
    from leonid_core.timeutil import to_mjd
    from tasks.backtest_tasks import _history, space_weather_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--histories", required=True)
    ap.add_argument("--at", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--cases", type=int, default=50)
    ap.add_argument("--dispersion", type=float, default=0.25)
    ap.add_argument("--dispersed", type=_parse_combo, nargs="*",
                    default=[("default", "all", "seed"), ("msfc", "all", "seed"), ("observed", "all", "seed"),
                             ("observed", "30", "seed")],
                    help="SW/WINDOW/METHOD combinations also run dispersed")
    ap.add_argument("--sw", nargs="+", default=list(SW_CHOICES), choices=SW_CHOICES)
    ap.add_argument("--windows", nargs="+", default=list(WINDOWS), choices=WINDOWS)
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--norad-ids", default="", help="only these (comma list)")
    a = ap.parse_args(argv)
    at_mjd = float(to_mjd(a.at))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    history = _history(space_weather_params(None)["space_weather_file"])
    observed = HistoricalSpaceWeather(history)
    archive = default_archive()
    ids = [int(x) for x in a.norad_ids.split(",") if x.strip()] or None
    entries, index, _ = resolve_histories_dir(Path(a.histories), norad_ids=ids)
    truth = truths(Path(a.histories), [e.norad_id for e in entries])
    decay = index.set_index("norad_id")["decay_date"]
    rows, skipped, checks = [], {}, []
    t0 = time.time()
    for i, e in enumerate(entries):
        tr = truth.get(e.norad_id)
        if tr is None or tr <= at_mjd:
            skipped[e.norad_id] = "no truth after the date"
            continue
        table, _ = parse_history_file(e.path, e.fmt, expected_norad_id=e.norad_id)
        r = object_rows(e.norad_id, table, tr, at_mjd, history, observed, archive, a, set(a.dispersed))
        if isinstance(r, str):
            skipped[e.norad_id] = r
            continue
        rows += r
        dd = decay.get(e.norad_id)
        checks.append({"norad_id": e.norad_id, "truth_mjd": tr,
                       "decay_minus_truth_days": (float(decay_date_to_mjd(dd)) - tr) if dd == dd and dd else None})
        print(f"[{i + 1}/{len(entries)}] {e.norad_id} done ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    df.to_parquet(out / "decomposition_rows.parquet")
    s = summarise(df)
    ck = pd.DataFrame(checks)
    res = {"at": a.at, "n_objects": int(df["norad_id"].nunique()), "skipped": {str(k): v for k, v in skipped.items()},
           "cases": a.cases, "dispersion": a.dispersion, "runtime_s": time.time() - t0,
           "decay_minus_truth_days": ck["decay_minus_truth_days"].describe().to_dict(),
           "summary": s.to_dict(orient="records")}
    (out / "decomposition.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    pd.set_option("display.width", 200)
    print(f"forecast at {a.at}: {res['n_objects']} objects, {len(skipped)} skipped, {res['runtime_s']:.0f} s")
    print("SATCAT decay - 300 km truth [d]:", {k: round(v, 2) for k, v in res["decay_minus_truth_days"].items()})
    print(s[s["life_bin"] == "all"].to_string(index=False))
    print(s[s["life_bin"] != "all"].to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
