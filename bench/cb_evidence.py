"""Evidence for the C_B estimation (issue 3) over a directory of TLE histories.

    python bench/cb_evidence.py --histories /work/shared/data/tle --out OUT [--workers 2]

The histories directory is laid out like the shared data: ``index.csv`` (``norad_id,
decay_date, format, ...``) and ``histories/<norad_id>.<tle|csv>``.

Per object:

1. Truth: the persistent 300 km mean-SMA-altitude crossing (:func:`leonid_core.backtest.truth.find_truth`).
2. **Perfect-knowledge** C_B: element sets with epoch <= truth (strictly causal: the
   instantaneous C_B and the cross-tag screening are recomputed on that truncated
   history), filtered estimate over the final year ``(truth - 365 d, truth]``; plus the
   median BSTAR conversion and the median unfiltered instantaneous C_B of that window.
   Variants (``final_year_variants``): without level-step truncation, and with the
   exposure-weighted estimator (``CbFilterConfig.estimator='exposure'``).
   Closure: each final-year pair propagated with its own C_B vs its observed SMA change.
3. **Prior windows** ending at the start date ``truth - 365 d`` (history truncated there):
   7 d, 30 d, 1 yr and all data -> convergence rates per window.
4. Accuracy check: propagate (leonid_core.dynamics.propagator, observed space weather) from the
   element set at or before ``truth - 365 d`` with the final-year filtered C_B, and for
   comparison with the BSTAR and the instantaneous-median C_B; error = predicted - truth
   crossing [days].

Outputs in OUT: ``objects.jsonl`` (one record per object), ``summary.json`` (the evidence
numbers), ``fig7_cb_distribution.png`` and ``fig3_<norad>.png`` (one example trace), and
``pairs/<norad>.parquet`` (the final-year-truncated pair tables, for re-plotting).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from leonid_core.drag.filtering import CbFilterConfig

LEAD_DAYS = 365.0
PRIOR_WINDOWS = {"7d": 7.0, "30d": 30.0, "1yr": 365.0, "all": None}
_SW = None
_CFG = None
VARIANTS = {  # alternative final-year estimates, propagated for comparison
    "nostep": CbFilterConfig(step_z=np.inf),
    "exposure": CbFilterConfig(estimator="exposure"),
    "exposure_nostep": CbFilterConfig(estimator="exposure", step_z=np.inf),
}


def _init_worker(sw_file, path="sgp4"):
    global _SW, _CFG
    from leonid_core.drag.estimation import CbPairConfig

    _CFG = CbPairConfig(path=path)
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    _SW = HistoricalSpaceWeather(latest_history(sw_file))


def _history_path(root: Path, norad_id: int, fmt: str) -> Path:
    ext = "csv" if "csv" in fmt else ("json" if "json" in fmt else "tle")
    return root / "histories" / f"{norad_id}.{ext}"


def process_object(args) -> dict:
    root, row, out_dir = args
    from leonid_core.drag.estimation import instantaneous_cb_from_frame
    from leonid_core.drag.filtering import estimate_cb
    from leonid_core.dynamics.propagator import MeanElements, propagate
    from leonid_core.elements.history import parse_history_file
    from leonid_core.backtest.truth import decay_date_to_mjd, find_truth, start_state_index

    nid = int(row["norad_id"])
    rec = {"norad_id": nid, "object_name": row.get("object_name"), "object_type": row.get("object_type")}
    t0 = time.time()
    try:
        df, report = parse_history_file(_history_path(Path(root), nid, row["format"]), row["format"])
        df = df.sort_values("epoch_mjd").reset_index(drop=True)
        rec["n_sets_parsed"] = int(len(df))
        truth = find_truth(df["epoch_mjd"].to_numpy(), df["sma_alt_km"].to_numpy(),
                           decay_date_to_mjd(row["decay_date"]), label=f"NORAD {nid}")
        t_truth = truth.truth_mjd
        rec.update(truth_mjd=t_truth, truth_method=truth.method)
        # 2. perfect knowledge: history up to the truth
        hist = df[df["epoch_mjd"] <= t_truth]
        inst = instantaneous_cb_from_frame(hist, _SW, object_id=str(nid), config=_CFG)
        rec["counts"] = inst.counts
        final = estimate_cb(inst, at_mjd=t_truth, lookback_days=LEAD_DAYS)
        rec["final_year"] = final.to_dict()
        variants = {}
        for vname, cfg in VARIANTS.items():
            variants[vname] = estimate_cb(inst, at_mjd=t_truth, lookback_days=LEAD_DAYS, config=cfg)
        rec["final_year_variants"] = {k: v.to_dict() for k, v in variants.items()}
        rec["closure"] = _closure(df, inst.pairs, t_truth)
        allp = inst.pairs.copy()
        allp["norad_id"] = nid
        (Path(out_dir) / "pairs").mkdir(exist_ok=True)
        allp.to_parquet(Path(out_dir) / "pairs" / f"{nid}.parquet")
        # 3. prior windows ending at the start date
        t_start = t_truth - LEAD_DAYS
        prior = df[df["epoch_mjd"] <= t_start]
        rec["prior"] = {}
        if len(prior) >= 2:
            inst_p = instantaneous_cb_from_frame(prior, _SW, object_id=str(nid), config=_CFG)
            for name, lb in PRIOR_WINDOWS.items():
                rec["prior"][name] = estimate_cb(inst_p, at_mjd=t_start, lookback_days=lb).to_dict()
        # 4. accuracy check from the start state
        try:
            i0, offset = start_state_index(df["epoch_mjd"].to_numpy(), t_truth, LEAD_DAYS)
        except ValueError as exc:
            rec["propagation"] = {"skipped": str(exc)}
        else:
            r0 = df.iloc[i0]
            el = MeanElements(a_km=np.array([r0["sma_km"]]), e=np.array([r0["eccentricity"]]),
                              inc_rad=np.deg2rad([r0["inclination_deg"]]), raan_rad=np.deg2rad([r0["raan_deg"]]),
                              argp_rad=np.deg2rad([r0["argp_deg"]]))
            cbs = {"filtered": final.cb_m2_per_kg, "bstar": final.cb_bstar_m2_per_kg,
                   "instantaneous_median": final.cb_instantaneous_median_m2_per_kg}
            cbs.update({f"filtered_{k}": v.cb_m2_per_kg for k, v in variants.items()})
            names = [k for k, v in cbs.items() if np.isfinite(v) and v > 0]
            prop = {"start_mjd": float(r0["epoch_mjd"]), "start_offset_days": offset,
                    "start_sma_alt_km": float(r0["sma_alt_km"])}
            if names:
                res = propagate(el, float(r0["epoch_mjd"]), np.array([cbs[k] for k in names]), _SW,
                                max_days=4 * 365.25, stop_at_coverage_end=True)
                for k, d, st in zip(names, res.deorbit_mjd, res.status):
                    prop[k] = {"cb_m2_per_kg": cbs[k], "pred_mjd": float(d), "status": str(st),
                               "error_days": float(d - t_truth) if np.isfinite(d) else None}
            rec["propagation"] = prop
    except Exception as exc:  # recorded per object, counted in the summary
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=3)
    rec["seconds"] = time.time() - t0
    return rec


def _closure(df: pd.DataFrame, pairs: pd.DataFrame, t_truth: float, n_max: int = 12) -> dict:
    """Consistency of the C_B definition with the propagator: propagate the first element
    set of up to ``n_max`` final-year pairs over the pair interval with that pair's own
    instantaneous C_B; ratio of propagated to observed mean-SMA change (1 = consistent)."""
    from leonid_core.dynamics.propagator import MeanElements, propagate

    p = pairs[(pairs["reject_reason"] == "") & (pairs["t2_mjd"] > t_truth - LEAD_DAYS)
              & (pairs["cb_m2_per_kg"] > 0) & (pairs["da_km"] < 0)]
    if len(p) == 0:
        return {"n": 0}
    p = p.iloc[np.unique(np.linspace(0, len(p) - 1, min(n_max, len(p))).astype(int))]
    ep = df["epoch_mjd"].to_numpy()
    ratios = []
    for _, q in p.iterrows():
        r0 = df.iloc[int(np.argmin(np.abs(ep - q["t1_mjd"])))]
        el = MeanElements(a_km=np.array([r0["sma_km"]]), e=np.array([r0["eccentricity"]]),
                          inc_rad=np.deg2rad([r0["inclination_deg"]]), raan_rad=np.deg2rad([r0["raan_deg"]]),
                          argp_rad=np.deg2rad([r0["argp_deg"]]))
        res = propagate(el, float(r0["epoch_mjd"]), np.array([q["cb_m2_per_kg"]]), _SW,
                        max_days=float(q["dt_days"]), threshold_km=100.0)
        ratios.append(float((res.final_a_km[0] - r0["sma_km"]) / q["da_km"]))
    return {"n": len(ratios), "median_da_ratio": float(np.median(ratios))}


def _pct(x, qs=(0, 5, 25, 50, 75, 95, 100)):
    x = np.asarray([v for v in x if v is not None and np.isfinite(v)], float)
    if x.size == 0:
        return {}
    return {f"p{q}": float(np.percentile(x, q)) for q in qs} | {"n": int(x.size)}


def summarize(recs: list[dict]) -> dict:
    ok = [r for r in recs if "error" not in r]
    s = {"n_objects": len(recs), "n_failed": len(recs) - len(ok),
         "failed": {str(r["norad_id"]): r["error"] for r in recs if "error" in r}}
    fy = [r["final_year"] for r in ok]
    conv = [f for f in fy if f["converged"]]
    s["final_year_convergence_rate"] = len(conv) / len(fy) if fy else None
    s["final_year_not_converged"] = {str(r["norad_id"]): r["final_year"]["reason"] for r in ok
                                     if not r["final_year"]["converged"]}
    s["ratio_bstar_over_filtered"] = _pct([f["cb_bstar_m2_per_kg"] / f["cb_m2_per_kg"] for f in conv])
    s["ratio_bstar_over_instantaneous"] = _pct(
        [f["cb_bstar_m2_per_kg"] / f["cb_instantaneous_median_m2_per_kg"] for f in conv
         if f["cb_instantaneous_median_m2_per_kg"]])
    s["ratio_instantaneous_over_filtered"] = _pct(
        [f["cb_instantaneous_median_m2_per_kg"] / f["cb_m2_per_kg"] for f in conv
         if f["cb_instantaneous_median_m2_per_kg"]])
    s["cb_filtered_m2_per_kg"] = _pct([f["cb_m2_per_kg"] for f in conv])
    s["rel_sigma_filtered"] = _pct([f["cb_sigma_m2_per_kg"] / f["cb_m2_per_kg"] for f in conv])
    prior = {}
    for name in PRIOR_WINDOWS:
        est = [r["prior"][name] for r in ok if name in r.get("prior", {})]
        prior[name] = {"n": len(est), "convergence_rate": (sum(e["converged"] for e in est) / len(est)) if est else None,
                       "not_converged_reasons": pd.Series([e["reason"] for e in est if not e["converged"]],
                                                          dtype=object).value_counts().to_dict()}
    s["prior_window_convergence"] = prior
    rej, scr = {}, {}
    for r in ok:
        for k, v in r["final_year"]["n_pairs_rejected"].items():
            rej[k] = rej.get(k, 0) + v
        for k, v in r["counts"].items():
            scr[k] = scr.get(k, 0) + v
    s["final_year_pairs_rejected_by_reason"] = rej
    s["final_year_pairs_used"] = int(sum(f["n_pairs_used"] for f in fy))
    s["screening_counts_total"] = scr
    acc = {}
    for k in ("filtered", "bstar", "instantaneous_median") + tuple(f"filtered_{v}" for v in VARIANTS):
        errs = [r["propagation"][k]["error_days"] for r in ok
                if k in r.get("propagation", {}) and r["propagation"][k]["error_days"] is not None]
        nores = [str(r["norad_id"]) for r in ok if k in r.get("propagation", {})
                 and r["propagation"][k]["error_days"] is None]
        e = np.asarray(errs, float)
        acc[k] = {"n": int(e.size), "median_abs_error_days": float(np.median(np.abs(e))) if e.size else None,
                  "median_error_days": float(np.median(e)) if e.size else None,
                  "p90_abs_error_days": float(np.percentile(np.abs(e), 90)) if e.size else None,
                  "no_crossing_within_4yr_or_coverage": nores}
    s["accuracy_one_year_lead"] = acc
    s["accuracy_filtered_converged_only"] = None
    e = [r["propagation"]["filtered"]["error_days"] for r in ok if r["final_year"]["converged"]
         and "filtered" in r.get("propagation", {}) and r["propagation"]["filtered"]["error_days"] is not None]
    if e:
        s["accuracy_filtered_converged_only"] = {"n": len(e), "median_abs_error_days": float(np.median(np.abs(e)))}
    s["propagation_skipped"] = {str(r["norad_id"]): r["propagation"]["skipped"] for r in ok
                                if "skipped" in r.get("propagation", {})}
    s["closure_da_ratio_median_over_objects"] = _pct([r["closure"].get("median_da_ratio") for r in ok
                                                      if r.get("closure", {}).get("n")])
    s["seconds_total"] = float(sum(r["seconds"] for r in recs))
    return s


def make_figures(recs: list[dict], out: Path, example: int | None) -> None:
    from leonid_core.plotting.cb import plot_cb_distribution

    ok = [r for r in recs if "error" not in r and r["final_year"]["converged"]]
    plot_cb_distribution(
        [r["final_year"]["cb_bstar_m2_per_kg"] for r in ok],
        [r["final_year"]["cb_instantaneous_median_m2_per_kg"] for r in ok],
        [r["final_year"]["cb_m2_per_kg"] for r in ok],
        out / "fig7_cb_distribution.png",
        title=f"C_B over the final year before the 300 km crossing ({len(ok)} objects)",
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--histories", required=True, help="directory with index.csv and histories/")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--objects", default=None, help="comma-separated NORAD ids (default: all in index.csv)")
    ap.add_argument("--space-weather-file", default=None, help="default: the packaged observed history")
    ap.add_argument("--example", type=int, default=None, help="NORAD id for the Figure-3 trace")
    ap.add_argument("--path", choices=["sgp4", "mean_kepler"], default="sgp4",
                    help="geometry the density is sampled on (CbPairConfig.path)")
    args = ap.parse_args(argv)
    root, out = Path(args.histories), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    index = pd.read_csv(root / "index.csv")
    if args.objects:
        want = {int(x) for x in args.objects.split(",")}
        index = index[index["norad_id"].isin(want)]
    rows = [r for _, r in index.iterrows()]
    # big histories first so the pool stays busy
    rows.sort(key=lambda r: -os.path.getsize(_history_path(root, int(r["norad_id"]), r["format"])))
    jobs = [(str(root), dict(r), str(out)) for r in rows]
    recs = []
    with ProcessPoolExecutor(max_workers=args.workers, initializer=_init_worker,
                             initargs=(args.space_weather_file, args.path)) as ex, open(out / "objects.jsonl", "w") as fh:
        for rec in ex.map(process_object, jobs):
            recs.append(rec)
            fh.write(json.dumps(rec, default=float) + "\n")
            fh.flush()
            fy = rec.get("final_year", {})
            pr = rec.get("propagation", {}).get("filtered", {})
            print(f"{rec['norad_id']:>6} {rec['seconds']:6.1f}s  cb={fy.get('cb_m2_per_kg')}  "
                  f"conv={fy.get('converged')} {fy.get('reason', '')}  err={pr.get('error_days')}  "
                  f"{rec.get('error', '')}", file=sys.stderr, flush=True)
    summary = summarize(recs)
    summary["density_path"] = args.path
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    make_figures(recs, out, args.example)
    if args.example is not None:
        _example_figure(root, index, args.example, out, args.space_weather_file, args.path)
    print(json.dumps({k: summary[k] for k in ("n_objects", "n_failed", "final_year_convergence_rate",
                                              "ratio_bstar_over_filtered", "accuracy_one_year_lead",
                                              "prior_window_convergence")}, indent=1, default=float))
    return 0


def _example_figure(root: Path, index: pd.DataFrame, nid: int, out: Path, sw_file, path="sgp4") -> None:
    from leonid_core.drag.estimation import instantaneous_cb_from_frame
    from leonid_core.plotting.cb import plot_cb_trace
    from leonid_core.elements.history import parse_history_file

    _init_worker(sw_file, path)
    row = index[index["norad_id"] == nid].iloc[0]
    df, _ = parse_history_file(_history_path(root, nid, row["format"]), row["format"])
    inst = instantaneous_cb_from_frame(df, _SW, object_id=str(nid), config=_CFG)
    plot_cb_trace(inst, out / f"fig3_{nid}.png", space_weather=_SW,
                  title=f"NORAD {nid} {row.get('object_name', '')}")


if __name__ == "__main__":
    sys.exit(main())
