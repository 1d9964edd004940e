"""Test-set characterisation of a backtest run (thin: reads the ingest / cb artefacts, writes OUTDIR).

OUTDIR receives ``test_set.parquet`` (per set-up object: name, type, start state, truth, and
whether it has a DISCOS C_B when a DISCOS table was given), ``test_set_traces.parquet`` (mean
SMA altitude of every element set of each prediction year) and, with figures,
``test_set_sma_traces.png`` and ``test_set_characteristics.png``.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from leonid_core.backtest.testset import characterise, prediction_year_trace
from leonid_core.io.atomic import atomic_write_parquet
from leonid_core.store.artefact_store import ArtefactStore


def write_test_set(store: ArtefactStore, out_dir: str | Path, ingested: dict[int, dict], cb_keys: dict[int, str],
                   catalog_cb: dict[int, float] | None = None, *, figures: bool = True) -> dict:
    """Write the files of the module docstring; returns :func:`characterise`'s summary."""
    from tasks.report_tasks import objects_table

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    objects = objects_table(store, cb_keys)
    if objects.empty:
        return characterise(objects)
    objects.insert(1, "object_name", [ingested[int(n)].get("object_name") for n in objects["norad_id"]])
    objects.insert(2, "object_type", [ingested[int(n)].get("object_type") for n in objects["norad_id"]])
    if catalog_cb:
        objects["has_discos_cb"] = objects["norad_id"].isin(list(catalog_cb))
        objects["discos_cb_m2_per_kg"] = objects["norad_id"].map(catalog_cb).astype(float)
    traces = pd.concat([prediction_year_trace(int(r.norad_id), store.read_table("ingest", ingested[int(r.norad_id)]
                                                                                ["key"], "tle"),
                                              float(r.start_mjd), float(r.truth_mjd))
                        for r in objects.itertuples()], ignore_index=True)
    atomic_write_parquet(out / "test_set.parquet", objects)
    atomic_write_parquet(out / "test_set_traces.parquet", traces)
    summary = characterise(objects)
    if figures:
        from leonid_core.plotting.testset import plot_sma_traces, plot_test_set

        title = f"test set: {len(objects)} objects " + ", ".join(f"{v} {k}" for k, v in summary["object_types"].items())
        plot_sma_traces(traces, objects, out / "test_set_sma_traces.png", title=title)
        plot_test_set(objects, out / "test_set_characteristics.png", title=title)
    return summary
