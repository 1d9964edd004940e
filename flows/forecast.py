"""The operational forecast flow: deorbit-date distributions for objects flying at a date."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from prefect import flow

from flows import stages
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.store.steps import RunCounter
from tasks import backtest_tasks as bt
from tasks.forecast_tasks import forecast_object_step


def forecast(executor, histories: str | None = None, watch_list: str | None = None, at: str | None = None,
             cases: int = 100, dispersion: float = 0.10, lookback_days: float | None = 30.0,
             out: str | None = None, artefacts: str | None = None, norad_ids: list[int] | None = None,
             cb_source: str = "tle", discos: str | None = None, refresh: list[str] | None = None) -> dict:
    """Latest TLEs -> C_B -> the MSFC forecast published by ``at`` (default: now, UTC) ->
    the deorbit distribution per object. Objects that cannot be forecast are listed with why.

    ``cb_source="discos"``: C_B = 2.2 xSectAvg / mass from the DISCOS table ``discos`` instead of
    the TLE estimate (objects without mass/area are listed as not forecast, with the reason)."""
    from leonid_core.backtest.cb_source import check_cb_source
    from flows.ingest import fetch_latest_histories
    from leonid_core.timeutil import to_mjd

    store = stages.open_store(artefacts, refresh)
    counter = RunCounter(["ingest", "forecast"])
    ids = list(norad_ids or [])
    if watch_list:
        import pandas as pd

        ids += [int(i) for i in pd.read_csv(watch_list)["norad_id"]]
    if histories is None:
        if not ids:
            raise ValueError("forecast: give a histories directory or a watch-list")
        histories = str(fetch_latest_histories(ids))
    at_mjd = float(to_mjd(at)) if at else float(to_mjd(dt.datetime.now(dt.timezone.utc).replace(tzinfo=None)))
    ingested = stages.ingest_stage(executor, store, counter, histories, ids or None)
    sw_key, sw_in = bt.split_sw(bt.space_weather_params())
    catalog, discos_summary = None, None
    if check_cb_source(cb_source) != "tle":
        catalog, discos_summary = stages.discos_cb_stage(counter, {n: v["key"] for n, v in ingested.items()}, discos,
                                                         stage="forecast", runs="forecasts")
    items = [{"params": {"norad_id": nid, "at_mjd": at_mjd, "cases": int(cases), "dispersion": float(dispersion),
                         "lookback_days": lookback_days, **sw_key,
                         **({} if catalog is None else {"cb_source": cb_source, "catalog_cb_m2_per_kg": catalog[nid]})},
              "inputs": sw_in, "upstream": {"ingest": v["key"]}, "item": str(nid)} for nid, v in sorted(ingested.items())
             if catalog is None or nid in catalog]
    res = executor.map_steps(forecast_object_step, store, items, counter=counter, progress_key="forecast-progress")
    forecasts = [store.read_json("forecast", r.key, "summary") for r in res if r.ok]
    summary = {"at": at or "now", "at_mjd": at_mjd, "cb_source": cb_source, "discos": discos_summary,
               "forecasts": forecasts, **counter.summary()}
    if out:
        from tasks.report_tasks import summary_json

        summary_json(Path(out) / "forecast.json", summary)
    if executor.uses_prefect and forecasts:
        from tasks.artefact_tasks import publish_table

        publish_table([{k: f[k] for k in ("norad_id", "nominal_deorbit", "median_lifetime_years",
                                          "p_deorbit_within_1y")} | f["deorbit_quantiles"] for f in forecasts],
                      key="forecast-table", description="Deorbit-date distributions")
    return summary


@flow(name="leonid-forecast", task_runner=default_task_runner())
def forecast_flow(histories: str | None = None, watch_list: str | None = None, at: str | None = None,
                  cases: int = 100, dispersion: float = 0.10, lookback_days: float | None = 30.0,
                  out: str | None = None, artefacts: str | None = None, norad_ids: list[int] | None = None,
                  cb_source: str = "tle", discos: str | None = None,
                  refresh: list[str] | None = None) -> dict:
    return forecast(PrefectExecutor(), histories, watch_list, at, cases, dispersion, lookback_days, out, artefacts,
                    norad_ids, cb_source, discos, refresh)
