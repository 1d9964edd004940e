"""Writing a backtest run's outputs (OUTDIR files and figures) from the score artefacts.

Thin: every number comes from the score / propagate artefacts (leonid_core.backtest.report
computed them); this module gathers them into ``predictions.parquet``, ``scores.parquet``,
``summary.json`` and the figures, and renders the whitepaper's Table 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from leonid_core.backtest.cb_source import CB_SOURCE_LABELS
from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.io.atomic import atomic_write_parquet, atomic_write_text

SUMMARY_FIELDS = ("scenario", "dispersion", "cases", "n_objects", "median_crps_days", "median_crps_pct",
                  "p90_crps_days", "median_error_days", "cvm")


def choose_dispersion(sweep: list[dict]) -> dict:
    """The CvM-optimal entry of a dispersion sweep (ties: the smaller d)."""
    return min(sweep, key=lambda s: (s["cvm"], s["dispersion"]))


def table2_markdown(rows: list[dict]) -> str:
    """Table 2 (markdown); rows with a ``label`` (e.g. the catalog-C_B rows) show it after the scenario."""
    lines = ["| Scenario | d (CvM-optimal) | CvM | objects | median CRPS | 90th pct CRPS | median error |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        name = f"{r['scenario']}, {r['label']}" if r.get("label") else r["scenario"]
        lines.append(f"| {name} | {100 * r['dispersion']:.0f} % | {r['cvm']:.3f} | {r['n_objects']} | "
                     f"{r['median_crps_days']:.1f} d ({r['median_crps_pct']:.1f} %) | {r['p90_crps_days']:.1f} d | "
                     f"{r['median_error_days']:+.1f} d |")
    return "\n".join(lines)


def write_backtest_outputs(store: ArtefactStore, out_dir: str | Path, runs: dict, *, figures: bool = True,
                           example_history=None, cb_keys: dict[int, str] | None = None) -> dict:
    """``runs``: {scenario: [{"dispersion", "score_key", "propagate_keys": {id: key}}...]}.

    Writes OUTDIR/predictions.parquet (every scenario and dispersion; the columns say which),
    scores.parquet, and figures; returns the per-scenario summaries with the sweep and the
    chosen (CvM-optimal) dispersion. summary.json is written by the caller (it adds run info).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    preds, scores, table2, per_scenario = [], [], [], {}
    for scenario, entries in runs.items():
        sweep = []
        for e in entries:
            if e["score_key"] is None:
                continue
            s = store.read_json("score", e["score_key"], "summary")
            sweep.append({**s, "score_key": e["score_key"]})
            scores.append(store.read_table("score", e["score_key"], "scores"))
            for k in e["propagate_keys"].values():
                preds.append(store.read_table("propagate", k, "predictions"))
        if not sweep:
            continue
        best = choose_dispersion(sweep)
        chosen_entry = next(e for e in entries if e["score_key"] == best["score_key"])
        compute_s = sum(store.read_meta("propagate", k).get("compute_seconds", 0.0)
                        for k in chosen_entry["propagate_keys"].values())
        per_scenario[scenario] = {"chosen": {k: best[k] for k in SUMMARY_FIELDS},
                                  "propagation_compute_s": compute_s,
                                  "sweep": [{k: s[k] for k in SUMMARY_FIELDS} for s in sweep],
                                  "chosen_summary": best}
        src = chosen_entry.get("cb_source", "tle")
        per_scenario[scenario]["cb_source"] = src
        table2.append({**{k: best[k] for k in SUMMARY_FIELDS}, "propagation_compute_s": round(compute_s, 1),
                       "cb_source": src, **({"label": CB_SOURCE_LABELS[src]} if src != "tle" else {})})
        if figures:
            _figures(store, out, scenario, best, sweep, src)
    if preds:
        atomic_write_parquet(out / "predictions.parquet", pd.concat(preds, ignore_index=True))
    if scores:
        atomic_write_parquet(out / "scores.parquet", pd.concat(scores, ignore_index=True))
    write_table2(out, table2)
    objects = {}
    if cb_keys:
        ob = objects_table(store, cb_keys)
        atomic_write_parquet(out / "objects.parquet", ob)
        if len(ob):
            objects = {"n": int(len(ob)), "truth_methods": ob["truth_method"].value_counts().to_dict(),
                       "start_offset_days_median": float(ob["start_offset_days"].median()),
                       "start_offset_days_max": float(ob["start_offset_days"].max())}
    if figures and example_history is not None:
        example_history(out)
    return {"per_scenario": per_scenario, "table2": table2, "objects": objects}


def objects_table(store: ArtefactStore, cb_keys: dict[int, str]) -> pd.DataFrame:
    """Per object: truth (epoch, method), start state and its offset from truth - lead, from
    the cb (set-up) artefacts."""
    from leonid_core.timeutil import mjd_to_datetime64

    rows = []
    for nid, key in sorted(cb_keys.items()):
        m = store.read_json("cb", key, "setup")
        t = m["truth"]
        rows.append({"norad_id": int(nid), "truth_mjd": t["truth_mjd"], "truth_method": t["method"],
                     "start_mjd": m["start_mjd"], "start_offset_days": m["start_offset_days"],
                     "start_sma_alt_km": m["elements"]["a_km"] - 6378.137, "start_e": m["elements"]["e"],
                     "start_inc_deg": float(np.rad2deg(m["elements"]["inc_rad"])),
                     "decay_mjd": m.get("decay_mjd")})
    df = pd.DataFrame(rows)
    if len(df):
        df["truth_epoch"] = mjd_to_datetime64(df["truth_mjd"].to_numpy(float))
        df["start_epoch"] = mjd_to_datetime64(df["start_mjd"].to_numpy(float))
    return df


def write_table2(out_dir: str | Path, rows: list[dict]) -> None:
    """OUTDIR/table2.md from Table 2 rows."""
    atomic_write_text(Path(out_dir) / "table2.md", table2_markdown(rows) + "\n")


def _figures(store, out: Path, name: str, best: dict, sweep: list[dict], cb_source: str = "tle") -> None:
    from leonid_core.plotting.backtest import plot_calibration, plot_dispersion_sweep, plot_score_histograms

    sc = store.read_table("score", best["score_key"], "scores")
    d = best["dispersion"]
    scenario = name
    title = (f"{best['scenario']}, d = {100 * d:.0f} %, {best['n_objects']} objects"
             + ("" if cb_source == "tle" else f", {CB_SOURCE_LABELS[cb_source]}"))
    plot_score_histograms(sc, out / f"{scenario}_scores.png", title=title)
    plot_calibration(sc["rank_percentile"], out / f"{scenario}_calibration.png", best["cvm"], title=title)
    if len(sweep) > 1:
        sw = pd.DataFrame(sweep).sort_values("dispersion")
        plot_dispersion_sweep(sw, out / f"{scenario}_dispersion_sweep.png", title=f"{scenario}: dispersion sweep")


def example_propagation_figure(store: ArtefactStore, cb_key: str, scenario: str, dispersion: float, cases: int,
                               space_weather_file: str, out_png: Path, lookback_days: float = 30.0,
                               catalog_cb: float | None = None, solar_forecast: str = "default",
                               cb_method: str = "solar-corrected") -> Path:
    """Re-run one object's cases with the element history recorded and draw Figure 8
    (``catalog_cb`` [m^2/kg]: with that catalog C_B instead of the TLE estimate)."""
    from leonid_core.backtest.cb_source import catalog_cb_estimate
    from leonid_core.backtest.predict import predict_object
    from leonid_core.plotting.backtest import plot_example_propagation
    from leonid_core.timeutil import mjd_to_iso
    from tasks.backtest_tasks import _history, load_setup

    setup = load_setup(store, cb_key)
    hist = _history(space_weather_file)
    from leonid_core.io.msfc_files import default_archive

    cb = None if catalog_cb is None else catalog_cb_estimate(catalog_cb, setup.start_mjd, str(setup.norad_id))
    p = predict_object(setup, scenario, dispersion, cases, hist, lookback_days=lookback_days, record_history=True,
                       archive=default_archive() if scenario == "predictive" else None, cb=cb,
                       solar_forecast=solar_forecast, cb_method=cb_method)
    sets = setup.inst_to_truth.sets
    sets = sets[sets["epoch_mjd"] >= setup.start_mjd - 30]
    t0, t1 = setup.start_mjd - 5, setup.truth_mjd + 60
    m = (hist.mjd >= t0) & (hist.mjd <= t1)
    err = p.predictions["predicted_mjd"].to_numpy() - setup.truth_mjd
    return plot_example_propagation(
        p.result.history, sets["epoch_mjd"], sets["sma_alt_km"], setup.truth_mjd, hist.mjd[m], hist.f107_obs[m],
        out_png,
        title=(f"NORAD {setup.norad_id}, {scenario}, d = {100 * dispersion:.0f} %: C_B {p.cb.cb_m2_per_kg:.4f} m²/kg, "
               f"truth {mjd_to_iso(setup.truth_mjd)[:10]}, nominal error {err[0]:+.1f} d"),
    )


def summary_json(path: Path, summary: dict) -> None:
    """``summary`` as JSON (:func:`leonid_core.jsonable.to_jsonable`; NaN written as null), atomically."""
    from leonid_core.jsonable import to_jsonable

    text = json.dumps(to_jsonable(summary, Path(path).name, non_finite="null"), indent=2)
    atomic_write_text(Path(path), text + "\n")
