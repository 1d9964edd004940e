"""Writing a backtest run's outputs (OUTDIR files and figures) from the score artefacts.

Thin: every number comes from the score / propagate artefacts (leonid_core.backtest.report
computed them, leonid_core.backtest.run_report decides what is reported); this module
gathers them into ``predictions.parquet``, ``scores.parquet``, ``table2.md``, ``summary.json``,
``exclusions.csv``, ``lookback_study.json``, the figures and the markdown report.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from leonid_core.backtest.cb_source import CB_SOURCE_LABELS
from leonid_core.backtest import run_report as rr
from leonid_core.backtest.run_report import scenario_result, table2_markdown, table2_rows
from leonid_core.io.atomic import atomic_write_parquet, atomic_write_text
from leonid_core.store.artefact_store import ArtefactStore


def write_backtest_outputs(store: ArtefactStore, out_dir: str | Path, runs: dict, *, figures: bool = True,
                           cb_keys: dict[int, str] | None = None, cb_method: str | None = None) -> dict:
    """``runs``: {name: {"scenario", "cb_source", "choice": auto|given|sweep, "entries":
    [{"dispersion", "score_key", "propagate_keys": {id: key}, "cases"}...]}} (the name is the
    scenario, or ``<scenario>_<source>`` for the catalog runs of a C_B-source comparison).

    Writes OUTDIR/predictions.parquet (every scenario and dispersion; the columns say which),
    scores.parquet, objects.parquet, table2.md (naming ``cb_method``) and the figures; returns the per-scenario
    results (chosen d, how, the sweep). summary.json is written by the caller.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    preds, scores, per_scenario = [], [], {}
    for name, run in runs.items():
        entries = [e for e in run["entries"] if e["score_key"] is not None]
        sweep = []
        for e in entries:
            sweep.append({**store.read_json("score", e["score_key"], "summary"), "score_key": e["score_key"]})
            scores.append(store.read_table("score", e["score_key"], "scores"))
            preds += [store.read_table("propagate", k, "predictions") for k in e["propagate_keys"].values()]
        if not sweep:
            continue
        res = scenario_result(run.get("scenario", name), sweep, run["choice"])
        chosen = next(e for e in entries if e["score_key"] == res["chosen_score_key"])
        res["propagation_compute_s"] = sum(store.read_meta("propagate", k).get("compute_seconds", 0.0)
                                           for k in chosen["propagate_keys"].values())
        res["cases"] = chosen["cases"]
        src = run.get("cb_source", "tle")
        res["cb_source"] = src
        if src != "tle":
            res["label"] = CB_SOURCE_LABELS[src]
        per_scenario[name] = res
        if figures:
            _figures(store, out, name, res, sweep, src)
    if preds:
        atomic_write_parquet(out / "predictions.parquet", pd.concat(preds, ignore_index=True))
    if scores:
        atomic_write_parquet(out / "scores.parquet", pd.concat(scores, ignore_index=True))
    write_table2(out, table2_rows(per_scenario), cb_method)
    objects = {}
    if cb_keys:
        ob = objects_table(store, cb_keys)
        atomic_write_parquet(out / "objects.parquet", ob)
        if len(ob):
            objects = {"n": int(len(ob)), "truth_methods": ob["truth_method"].value_counts().to_dict(),
                       "start_offset_days_median": float(ob["start_offset_days"].median()),
                       "start_offset_days_max": float(ob["start_offset_days"].max())}
    return {"per_scenario": per_scenario, "objects": objects}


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


def write_table2(out_dir: str | Path, rows: list[dict], cb_method: str | None = None) -> None:
    """OUTDIR/table2.md from Table 2 rows (``cb_method``: the run's, named under the table)."""
    atomic_write_text(Path(out_dir) / "table2.md", table2_markdown(rows, cb_method) + "\n")


def _figures(store, out: Path, name: str, res: dict, sweep: list[dict], cb_source: str = "tle") -> None:
    from leonid_core.plotting.backtest import plot_calibration, plot_dispersion_sweep, plot_score_histograms

    best = res["chosen"]
    sc = store.read_table("score", res["chosen_score_key"], "scores")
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
                               cb_method: str = "solar-corrected", driver_fluctuations: str = "none") -> Path:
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
                       solar_forecast=solar_forecast, cb_method=cb_method,
                       fluctuations=driver_fluctuations if scenario == "predictive" else "none")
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


EXCLUSIONS_FILE = "exclusions.csv"


def exclusions_csv(path: Path, excluded) -> Path:
    """The run's exclusions as CSV (``norad_id,stage,reason``; a header only when there are
    none), atomically. ``excluded``: records with ``norad_id`` (or ``item``), ``stage``, ``reason``."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["norad_id", "stage", "reason"])
    for e in excluded:
        w.writerow([e.get("norad_id", e.get("item")), e.get("stage", ""), " ".join(str(e.get("reason", "")).split())])
    return atomic_write_text(Path(path), buf.getvalue())


def write_example_figure(store: ArtefactStore, per_scenario: dict, cb_keys: dict[int, str], sw_params: dict,
                         out: Path, lookback_days: float, catalog_cb: dict[int, float], solar_forecast: str = "default",
                         cb_method: str = "solar-corrected", driver_fluctuations: str = "none") -> Path | None:
    """OUTDIR/example_propagation.png (whitepaper Figure 8): the object with the median CRPS
    (:func:`leonid_core.backtest.run_report.example_object`) of the first run, at its chosen d;
    a catalog-C_B run propagates its catalog C_B against plain NRLMSISE-00 (as its predictions).
    None when that run scored no object."""
    from leonid_core.backtest.cb_source import CATALOG_CB_METHOD

    res = next(iter(per_scenario.values()))
    sc = store.read_table("score", res["chosen_score_key"], "scores")
    nid = rr.example_object(sc[["norad_id", "crps_days"]].to_dict("records"))
    if nid is None:
        return None
    tle = res.get("cb_source", "tle") == "tle"
    return example_propagation_figure(
        store, cb_keys[nid], res["chosen"]["scenario"], res["chosen"]["dispersion"], res["cases"],
        sw_params["space_weather_file"], Path(out) / "example_propagation.png", lookback_days,
        catalog_cb=None if tle else catalog_cb.get(nid), solar_forecast=solar_forecast,
        cb_method=cb_method if tle else CATALOG_CB_METHOD, driver_fluctuations=driver_fluctuations)


def write_lookback_study(store: ArtefactStore, out_dir: str | Path, study_runs: list[dict], *,
                         figures: bool = True) -> list[dict]:
    """The C_B lookback study (whitepaper Figure 11) from its score artefacts. ``study_runs``:
    [{"lookback_days", "entries": [{"dispersion", "score_key"}...]}...] (a score key None:
    nothing scored at that d). Per window with a scored d: its CvM-optimal d and the sweep
    (:func:`leonid_core.backtest.run_report.lookback_study_entry`). Writes
    OUTDIR/lookback_study.json and, with ``figures``, lookback_study.png when any window was
    scored; returns the entries (the summary's ``lookback_study``)."""
    study = []
    for run in study_runs:
        sweep = [store.read_json("score", e["score_key"], "summary") for e in run["entries"] if e["score_key"]]
        if sweep:
            study.append(rr.lookback_study_entry(run["lookback_days"], sweep))
    if study:
        out = Path(out_dir)
        summary_json(out / "lookback_study.json", {"lookback_study": study})
        if figures:
            from leonid_core.plotting.backtest import plot_lookback_study

            plot_lookback_study(pd.DataFrame(study), out / "lookback_study.png",
                                title="C_B lookback window (historical scenario, CvM-optimal d)")
    return study


def report_markdown(out: Path, summary: dict, report_key: str) -> str:
    """The run's markdown report (the Prefect artifact ``report_key``): header, Table 2 and
    every figure of OUTDIR embedded as a data URL."""
    import base64

    parts = [rr.report_header(summary, report_key), "", "## Table 2", "",
             rr.table2_markdown(summary["table2"], summary.get("cb_method")) if summary["table2"]
             else "No object could be scored.", ""]
    for png in sorted(Path(out).glob("*.png")):
        data = base64.b64encode(png.read_bytes()).decode()
        title = rr.figure_heading(png.stem)
        parts += [f"## {title}", f"![{title}](data:image/png;base64,{data})", ""]
    return "\n".join(parts)


def summary_json(path: Path, summary: dict) -> None:
    """``summary`` as JSON (:func:`leonid_core.jsonable.to_jsonable`; NaN written as null), atomically."""
    from leonid_core.jsonable import to_jsonable

    text = json.dumps(to_jsonable(summary, Path(path).name, non_finite="null"), indent=2)
    atomic_write_text(Path(path), text + "\n")
