"""The C_B-source comparison report of a ``--compare-cb-sources`` backtest (thin: reads the
score / propagate artefacts, calls leonid_core, writes OUTDIR files).

OUTDIR receives ``cb_comparison.json`` (per scenario: the summary of
:func:`leonid_core.backtest.cb_comparison.compare_scores` -- objects with both, median CRPS
both ways and their ratio -- and the Table 2 rows on those objects), ``cb_comparison.parquet``
(per object and scenario: CRPS, nominal error and C_B of both methods) and
``<scenario>_cb_comparison.png`` (scatter with the 1:1 line, CDFs). Each method is taken at
its own CvM-optimal dispersion of the run's sweep.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from leonid_core.backtest.cb_comparison import compare_scores
from leonid_core.backtest.cb_source import CB_SOURCE_LABELS
from leonid_core.backtest.run_report import SUMMARY_FIELDS
from leonid_core.io.atomic import atomic_write_parquet, atomic_write_text
from leonid_core.store.artefact_store import ArtefactStore



def run_name(scenario: str, cb_source: str, compare: bool) -> str:
    """Name of a scenario's run in the outputs: the scenario, ``<scenario>_<source>`` for the
    catalog runs of a comparison."""
    return scenario if (cb_source == "tle" or not compare) else f"{scenario}_{cb_source}"


def _subset_row(store: ArtefactStore, score_key: str, ids: set[int], n_boot: int, cb_source: str) -> dict:
    """Table 2 row of one run's chosen dispersion restricted to the objects ``ids`` (rescored
    from its predictions, so it is recomputable from predictions.parquet)."""
    from leonid_core.backtest.report import score_predictions

    keys = store.read_meta("score", score_key)["upstream"]["propagate"]
    pred = pd.concat([store.read_table("propagate", k, "predictions") for k in keys], ignore_index=True)
    _, s = score_predictions(pred[pred["norad_id"].isin(ids)], n_boot=n_boot)
    label = (CB_SOURCE_LABELS[cb_source] if cb_source != "tle"
             else f"{CB_SOURCE_LABELS['tle']}, the same {len(ids)} objects")
    return {**{k: s[k] for k in SUMMARY_FIELDS}, "cb_source": cb_source, "label": label, "subset": "both C_B sources"}


def write_cb_comparisons(store: ArtefactStore, out_dir: str | Path, scenarios, per_scenario: dict, *,
                         n_boot: int = 100, figures: bool = True, catalog_source: str = "discos") -> list[dict]:
    """The report for every scenario with both runs (see module docstring); returns the
    per-scenario summaries, each with its ``table2`` rows."""
    out = Path(out_dir)
    summaries, tables = [], []
    for scenario in scenarios:
        tle = per_scenario.get(run_name(scenario, "tle", True))
        cat = per_scenario.get(run_name(scenario, catalog_source, True))
        if not tle or not cat:
            continue
        tk, ck = tle["chosen_summary"]["score_key"], cat["chosen_summary"]["score_key"]
        table, summary = compare_scores(store.read_table("score", tk, "scores"),
                                        store.read_table("score", ck, "scores"), catalog_source)
        ids = set(int(i) for i in table["norad_id"])
        summary.update(dispersion_tle=tle["chosen"]["dispersion"],
                       **{f"dispersion_{catalog_source}": cat["chosen"]["dispersion"]},
                       table2=[_subset_row(store, tk, ids, n_boot, "tle"),
                               _subset_row(store, ck, ids, n_boot, catalog_source)])
        summaries.append(summary)
        tables.append(table.assign(scenario=scenario))
        if figures:
            from leonid_core.plotting.cb_comparison import plot_cb_comparison

            r = summary["ratio_median_crps"]
            plot_cb_comparison(table, out / f"{scenario}_cb_comparison.png", catalog_source,
                               title=f"{scenario}: {len(table)} objects with both C_B; median CRPS "
                                     f"{summary['median_crps_days_tle']:.1f} d (TLE) vs "
                                     f"{summary[f'median_crps_days_{catalog_source}']:.1f} d "
                                     f"({catalog_source.upper()}), ratio {r:.2f}" if r else "")
    if summaries:
        atomic_write_parquet(out / "cb_comparison.parquet", pd.concat(tables, ignore_index=True))
        atomic_write_text(out / "cb_comparison.json", json.dumps({"cb_comparison": summaries}, indent=2) + "\n")
    return summaries


def comparison_table2(rows: list[dict], comparisons: list[dict], per_scenario: dict) -> list[dict]:
    """Table 2 of a comparison run: the TLE rows over all objects, then per scenario the TLE and
    the catalog row on the objects with both (the catalog run's own row is replaced by it),
    each at its run's d and saying how that run chose it."""
    keep = [r for r in rows if r.get("cb_source", "tle") == "tle"]
    subset = [{**r, "dispersion_choice": per_scenario[run_name(r["scenario"], r["cb_source"], True)]
               ["dispersion_choice"]} for c in comparisons for r in c["table2"]]
    return keep + subset
