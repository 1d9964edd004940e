"""Executor-level implementations of the pipeline stages (shared by the stage flows and the
backtest flow; no numerics here -- they build the items, map the cached steps, collect).

Each ``*_stage`` function takes an executor (:class:`flows.runtime.PrefectExecutor` inside a
flow, :class:`flows.runtime.DirectExecutor` for ``--no-prefect``), the artefact store and a
:class:`leonid_core.store.steps.RunCounter`, and returns what the next stage needs.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from flows.runtime import choose_batch_size
from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD
from leonid_core.io.tle_store import embedded_sample_dir
from leonid_core.store.keys import file_fingerprint
from tasks import backtest_tasks as bt

#: measured seconds of compute per object and stage on a 2-core box (used to size tasks so
#: orchestration stays <= 5 % of compute; see bench/orchestration_overhead.py)
SECONDS_PER_OBJECT = {"ingest": 0.1, "cb": 1.5, "propagate": 2.5, "score": 0.5}


def _batch(executor, stage: str, n: int) -> int:
    if not getattr(executor, "uses_prefect", False):
        return max(1, n)  # direct runs: no per-task overhead to amortise
    return choose_batch_size(n, SECONDS_PER_OBJECT[stage], runner="dask")


def open_store(artefacts: str | None = None, refresh=None, *, runs=(), what: str = "this run"):
    """The run's artefact store (a directory or an fsspec URL; default ``$LEONID_ARTEFACTS``,
    else the per-user cache), recomputing the stages in ``refresh``. Debris of killed
    writers is removed first (dead processes on this host at once, other hosts' after a day),
    and how much is logged. ``runs``: the stages of the run (``what``); a refresh stage it
    does not have (``--refresh forecast`` in a backtest) recomputes nothing and is logged."""
    import logging

    from leonid_core.store.artefact_store import ArtefactStore
    from tasks.artefact_tasks import run_logger

    store = ArtefactStore(artefacts, refresh=refresh or ())
    absent = [s for s in (refresh or ()) if runs and s not in runs]
    if absent:
        run_logger().warning("refresh %s: %s has no %s stage (its stages: %s); nothing recomputed for it",
                             ", ".join(absent), what, "/".join(absent), ", ".join(runs))
    removed = store.clean_temp()
    if removed:
        logging.getLogger("leonid").info("artefact store %s: removed %d temporary writes of killed runs",
                                         store.url, removed)
    return store


def default_runs_dir(store) -> Path:
    """Where a run without an output folder writes: ``<store>/runs`` for a local store, else
    ``platformdirs.user_data_dir("leonid")/runs`` (figures and tables are local files)."""
    if store.local:
        return Path(store.root) / "runs"
    import platformdirs

    return Path(platformdirs.user_data_dir("leonid")) / "runs"




def expect(executor, stage: str, n_items: int) -> None:
    """Tell a Prefect executor how many artefacts of ``stage`` the run will handle (one
    progress artifact per stage per run); a no-op for the direct executor."""
    if hasattr(executor, "expect"):
        executor.expect(stage, n_items)


def ingest_stage(executor, store, counter, histories: str | None, norad_ids=None) -> dict[int, dict]:
    """One ingest artefact per indexed object -> {norad_id: {"key", "decay_mjd"}}.

    The index and the history files are resolved by :func:`leonid_core.io.tle_store.resolve_histories_dir`;
    every object problem it reports (missing file, unknown format, ...) is an exclusion.
    """
    from leonid_core.io.tle_store import resolve_histories_dir
    from leonid_core.store.inputs import publish_input
    from leonid_core.backtest.truth import decay_date_to_mjd

    root = (Path(histories) if histories else embedded_sample_dir()).resolve()
    entries, index, report = resolve_histories_dir(root, norad_ids=norad_ids)
    for p in report.object_problems:
        counter.exclude("ingest", str(p.norad_id if p.norad_id is not None else p.source), p.reason)
    by_id = index.set_index("norad_id")
    decay_by_id = by_id["decay_date"]
    items, decay, described = [], {}, {}
    for e in entries:
        dd = decay_by_id.get(e.norad_id)
        decay[e.norad_id] = None if dd is None or pd.isna(dd) else float(decay_date_to_mjd(dd))
        described[e.norad_id] = {c: _text(by_id[c].get(e.norad_id)) for c in ("object_name", "object_type")
                                 if c in by_id}
        items.append({"params": {"norad_id": e.norad_id, "format": e.fmt, "sha": file_fingerprint(e.path)},
                      "inputs": {"path": publish_input(store, e.path)}, "item": str(e.norad_id)})
    res = executor.map_steps(bt.ingest_object, store, items, batch_size=_batch(executor, "ingest", len(items)),
                             counter=counter, progress_key="ingest-progress")
    paths = {int(i["item"]): i["inputs"]["path"] for i in items}
    return {int(r.item): {"key": r.key, "decay_mjd": decay[int(r.item)], "path": paths[int(r.item)],
                          **described[int(r.item)]} for r in res if r.ok}


def _text(v) -> str | None:
    return None if v is None or pd.isna(v) or not str(v).strip() else str(v).strip()


def discos_cb_stage(counter, cb_keys: dict[int, str], discos: str | None, stage: str = "propagate",
                    runs: str = "catalog-C_B (discos) runs") -> tuple[dict[int, float], dict]:
    """The DISCOS C_B (2.2 xSectAvg / mass) of the objects of ``cb_keys`` -> ({norad_id: C_B m^2/kg}, summary).

    Objects without a usable mass and average cross-section (or absent from the table) are
    excluded from the ``runs`` with that reason (counted in ``counter`` under ``stage``)."""
    from leonid_core.catalog.discos import load_discos_cb

    if not discos:
        raise ValueError("C_B source 'discos' needs a DISCOS object table (--discos FILE; "
                         "Parquet/CSV with satno, mass [kg], xSectAvg [m^2])")
    cat = load_discos_cb(discos, norad_ids=sorted(cb_keys))
    for nid, reason in zip(cat.problems["norad_id"], cat.problems["reason"]):
        counter.exclude(stage, f"{int(nid)}:discos", f"no DISCOS C_B ({reason}); excluded from the {runs}")
    summary = {**cat.summary(), "sha": file_fingerprint(discos), "n_objects_asked": len(cb_keys)}
    return cat.as_mapping(), summary


def cb_stage(executor, store, counter, ingested: dict[int, dict], lead_days: float = 365.0,
             sw_params: dict | None = None) -> dict[int, str]:
    """One cb (set-up) artefact per ingested object -> {norad_id: cb key}."""
    sw_key, sw_in = bt.split_sw(sw_params or bt.space_weather_params(), store)
    items = [{"params": {"norad_id": nid, "decay_mjd": v["decay_mjd"], "lead_days": float(lead_days), **sw_key},
              "inputs": sw_in, "upstream": {"ingest": v["key"]}, "item": str(nid)}
             for nid, v in sorted(ingested.items())]
    res = executor.map_steps(bt.prepare_cb, store, items, batch_size=_batch(executor, "cb", len(items)),
                             counter=counter, progress_key="cb-progress")
    return {int(r.item): r.key for r in res if r.ok}


def propagate_stage(executor, store, counter, cb_keys: dict[int, str], scenario: str, dispersion: float,
                    cases: int, lookback_days: float = 30.0, sw_params: dict | None = None,
                    catalog_cb: dict[int, float] | None = None, cb_source: str = "tle",
                    solar_forecast: str = "default", cb_method: str = DEFAULT_CB_METHOD, *,
                    label: str = "", driver_fluctuations: str = "none") -> dict[int, str]:
    """One propagate artefact per object -> {norad_id: propagate key}. The predictive scenario's
    key carries the resolved solar-cycle forecast method (``default`` -> its name) and, when not
    ``none``, its ``driver_fluctuations`` (so the smooth runs' keys stay as they were). ``label``
    names the tasks (default ``"<scenario> d=<d>"``).

    ``cb_source`` other than ``tle`` (e.g. ``discos``): only the objects of ``catalog_cb``
    ({norad_id: C_B [m^2/kg]}), each with its catalog C_B in its key (the caller reports the
    objects without one) and plain NRLMSISE-00 (``CATALOG_CB_METHOD``, not ``cb_method``);
    the TLE keys stay as they were.
    """
    sw_key, sw_in = bt.split_sw(sw_params or bt.space_weather_params(), store)
    if scenario == "predictive":
        sw_in = {**sw_in, **bt.msfc_inputs(store)}
    params = {"scenario": scenario, "dispersion": float(dispersion), "cases": int(cases),
              "lookback_days": float(lookback_days), "cb_method": str(cb_method), **sw_key}
    if scenario == "predictive":
        from leonid_core.spaceweather.forecast_methods import resolve_method

        params["solar_forecast"] = resolve_method(solar_forecast)
        params["msfc_archive_sha"] = bt.msfc_archive_sha()  # a new or changed issue recomputes
        if driver_fluctuations != "none":
            params["driver_fluctuations"] = str(driver_fluctuations)
    if cb_source == "tle":
        objects = [(nid, k, params, "") for nid, k in sorted(cb_keys.items())]
    else:
        from leonid_core.backtest.cb_source import CATALOG_CB_METHOD

        objects = [(nid, k, {**params, "cb_source": cb_source, "catalog_cb_m2_per_kg": float(catalog_cb[nid]),
                             "cb_method": CATALOG_CB_METHOD},
                    f":{cb_source}") for nid, k in sorted(cb_keys.items()) if nid in (catalog_cb or {})]
    items = [{"params": p, "inputs": sw_in, "upstream": {"cb": k}, "item": f"{nid}:{scenario}:{dispersion:g}{tag}"}
             for nid, k, p, tag in objects]
    res = executor.map_steps(bt.propagate_object, store, items,
                             batch_size=_batch(executor, "propagate", len(items)), counter=counter,
                             progress_key="propagate-progress",
                             label=label or f"{scenario} d={dispersion:g}" + ("" if cb_source == "tle"
                                                                            else f" ({cb_source} C_B)"))
    return {int(r.item.split(":")[0]): r.key for r in res if r.ok}


def score_stage(executor, store, counter, propagate_keys: dict[int, str], scenario: str, dispersion: float,
                n_boot: int = 100, label: str = "", cb_source: str = "tle") -> str | None:
    """One score artefact over all objects -> its key (None when no object survived)."""
    if not propagate_keys:
        return None
    params = {"scenario": scenario, "dispersion": float(dispersion), "n_boot": int(n_boot)}
    if cb_source != "tle":
        params["cb_source"] = cb_source
    item = {"params": params, "upstream": {"propagate": [propagate_keys[n] for n in sorted(propagate_keys)]},
            "item": label or f"{scenario}:{dispersion:g}" + ("" if cb_source == "tle" else f":{cb_source}")}
    src = "" if cb_source == "tle" else f" ({cb_source} C_B)"
    name = f"{label or scenario} d={dispersion:g}{src} over {len(propagate_keys)} objects"
    res = executor.map_steps(bt.score_run, store, [item], counter=counter, progress_key="score-progress",
                             label=name)
    return res[0].key
