"""The operational forecast flow: deorbit-date distributions for objects flying at a date."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from typing import Literal

from prefect import flow

from flows import stages
from flows.propagate import SolarForecast
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest.scenarios import (DEFAULT_FORECAST_CASES, DEFAULT_FORECAST_CB_METHOD,
                                            DEFAULT_FORECAST_DISPERSION, RefreshStage)
from leonid_core.store.steps import RunCounter
from tasks import backtest_tasks as bt
from leonid_core.spaceweather.forecast_methods import resolve_method
from tasks.forecast_tasks import forecast_object_step

FIGURE = "forecast_deorbit_dates.png"


def default_at() -> str:
    """Now (UTC) to the minute, as the ISO string the forecast reports."""
    return dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%MZ")


def forecast(executor, histories: str | None = None, watch_list: str | None = None, at: str | None = None,
             cases: int = DEFAULT_FORECAST_CASES, dispersion: float | str = DEFAULT_FORECAST_DISPERSION,
             lookback_days: float | None = None,
             out: str | None = None, artefacts: str | None = None, norad_ids: list[int] | None = None,
             tle_warn_days: float = 3.0, space_weather_warn_days: float = 7.0,
             space_weather_file: str | None = None, cb_source: str = "tle", discos: str | None = None,
             refresh: list[str] | None = None, cb_method: str = DEFAULT_FORECAST_CB_METHOD,
             solar_forecast: str = "default", driver_fluctuations: str = "none") -> dict:
    """Latest element sets -> C_B -> observed space weather then the MSFC forecast published by
    ``at`` (default: now, UTC) -> the deorbit distribution per object. Objects that cannot be
    forecast are listed with why; ``out``: forecast.json, forecast.md and the figure there.

    ``cb_source="discos"``: C_B = 2.2 xSectAvg / mass from the DISCOS table ``discos`` instead of
    the TLE estimate (objects without mass/area are listed as not forecast, with the reason).
    ``dispersion``: a fraction, or ``"auto"`` = the predictive scenario's auto d for the C_B method
    the forecast propagates with. ``driver_fluctuations``: ``none`` (the smooth forecast level) or
    ``bootstrap`` (:mod:`leonid_core.spaceweather.fluctuations`), checked before anything starts."""
    from flows.ingest import watch_list_histories
    from leonid_core.spaceweather.fluctuations import check_fluctuations
    from leonid_core.backtest.cb_source import CATALOG_CB_METHOD, check_cb_source
    from leonid_core.backtest.scenarios import forecast_dispersion
    from leonid_core.timeutil import mjd_to_iso, to_mjd

    dispersion = forecast_dispersion(dispersion, CATALOG_CB_METHOD if check_cb_source(cb_source) != "tle"
                                     else cb_method)  # checked before anything starts
    try:
        driver_fluctuations = check_fluctuations(driver_fluctuations)
    except ValueError as exc:
        from leonid_core.errors import UsageError

        raise UsageError(str(exc)) from None
    store = stages.open_store(artefacts, refresh, runs=("ingest", "forecast"), what="a forecast")
    counter = RunCounter(["ingest", "forecast"])
    notes: list[str] = []
    histories, ids = watch_list_histories(executor, histories or "", watch_list or "", norad_ids, notes)
    at = at or default_at()
    at_mjd = float(to_mjd(at.rstrip("Z")))
    ingested = stages.ingest_stage(executor, store, counter, histories, ids or None)
    sw_key, sw_in = bt.split_sw(bt.space_weather_params(space_weather_file), store)
    sw_in = {**sw_in, **bt.msfc_inputs(store)}
    msfc_sha = bt.msfc_archive_sha()  # in the keys: a new or changed MSFC issue recomputes
    catalog, discos_summary = None, None
    if check_cb_source(cb_source) != "tle":
        catalog, discos_summary = stages.discos_cb_stage(counter, {n: v["key"] for n, v in ingested.items()}, discos,
                                                         stage="forecast", runs="forecasts")
    items = [{"params": {"norad_id": nid, "at_mjd": at_mjd, "cases": int(cases), "dispersion": float(dispersion),
                         "lookback_days": lookback_days, "tle_warn_days": float(tle_warn_days),
                         "space_weather_warn_days": float(space_weather_warn_days), "cb_method": cb_method,
                         "solar_forecast": resolve_method(solar_forecast), **sw_key,
                         # in the key only when not smooth: the smooth forecasts' keys stay as they were
                         **({} if driver_fluctuations == "none" else {"driver_fluctuations": driver_fluctuations}),
                         "msfc_archive_sha": msfc_sha,
                         **({} if catalog is None else {"cb_source": cb_source, "catalog_cb_m2_per_kg": catalog[nid],
                                                         "cb_method": CATALOG_CB_METHOD})},
              "inputs": {**sw_in, "history_file": v.get("path")}, "upstream": {"ingest": v["key"]}, "item": str(nid)}
             for nid, v in sorted(ingested.items()) if catalog is None or nid in catalog]
    res = executor.map_steps(forecast_object_step, store, items, counter=counter, progress_key="forecast-progress",
                             progress_description=f"forecast: {len(items)} objects")
    ok = [r for r in res if r.ok]
    forecasts = [store.read_json("forecast", r.key, "summary") for r in ok]
    summary = {"at": mjd_to_iso(at_mjd), "at_mjd": at_mjd, "histories": str(histories), "n_objects": len(ingested),
               "cb_source": cb_source, "discos": discos_summary, "notes": notes, "forecasts": forecasts,
               **counter.summary()}
    # M of "N of M objects excluded": the objects asked for (ingested + those whose ingest failed)
    summary["n_objects_total"] = len(ingested) + len({e["item"] for e in summary.get("excluded", [])
                                                      if e.get("stage") == "ingest"})
    if not forecasts:
        summary["message"] = no_forecast_message(summary)
    if out:
        summary["report"] = write_forecast_report(store, Path(out), summary, ok)
    if executor.uses_prefect:
        from leonid_core.operations.report_markdown import forecast_markdown
        from tasks.artefact_tasks import publish_markdown, publish_table

        publish_markdown(forecast_markdown(summary, summary.get("report", {}).get("figure")), key="forecast-report",
                         description=f"Deorbit forecast at {summary['at']}")
        if forecasts:
            publish_table([{k: f[k] for k in ("norad_id", "nominal_deorbit", "median_lifetime_years",
                                              "p_deorbit_within_1y", "p_deorbit_within_5y", "p_deorbit_within_25y",
                                              "cb_m2_per_kg", "cb_sigma_m2_per_kg")} | f["deorbit_quantiles"]
                           for f in forecasts], key="forecast-table", description="Deorbit-date distributions")
    return summary


def no_forecast_message(summary: dict) -> str:
    """Why nothing was forecast, in one line (the commonest exclusion reason and a way out)."""
    from collections import Counter

    reasons = Counter()
    for e in summary.get("excluded", []):
        r = e["reason"]
        reasons["no element set in the 30 days before the date (not flying then)" if "not known to be flying" in r
                else ("fewer than 3 element sets before the date" if "fewer than 3" in r else r)] += 1
    top = "; ".join(f"{n} x {r}" for r, n in reasons.most_common(3)) or "no object in the input"
    where = summary["histories"]
    if Path(where).resolve() == stages.embedded_sample_dir().resolve():
        where = "the embedded sample (six objects that decayed in 2024)"
    return (f"no object forecast at {summary['at'][:10]} out of {summary['n_objects']} in {where}: "
            f"{top}. Give objects flying then (--watch-list, --norad-ids, --histories) or another --at.")


def write_forecast_report(store, out: Path, summary: dict, results) -> dict:
    """forecast.json (per-object summaries), forecast.md and the deorbit-date figure in ``out``."""
    from leonid_core.operations.report_markdown import forecast_markdown
    from leonid_core.io.atomic import atomic_write_text
    from tasks.report_tasks import summary_json

    out.mkdir(parents=True, exist_ok=True)
    report = {"json": str(out / "forecast.json"), "markdown": str(out / "forecast.md")}
    if results:
        from leonid_core.plotting.lifetime import plot_deorbit_distributions

        rows = []
        for r in results:
            c = store.read_table("forecast", r.key, "cases")
            rows.append({"norad_id": int(c["norad_id"].iloc[0]), "deorbit_mjd": c["deorbit_mjd"].to_numpy(float)})
        plot_deorbit_distributions(rows, summary["at_mjd"], out / FIGURE)
        report["figure"] = FIGURE
    summary_json(out / "forecast.json", summary | {"report": report})
    from tasks.report_tasks import EXCLUSIONS_FILE, exclusions_csv

    exclusions_csv(out / EXCLUSIONS_FILE, summary.get("excluded", []))
    report["exclusions"] = str(out / EXCLUSIONS_FILE)
    atomic_write_text(out / "forecast.md", forecast_markdown(summary, report.get("figure")))
    return report


def forecast_from_parameters(executor, histories: str = "", watch_list: str = "", at: str = "",
                             cases: int = DEFAULT_FORECAST_CASES, dispersion: float | str = DEFAULT_FORECAST_DISPERSION,
                             lookback_days: float | str = "all", out: str = "", artefacts: str = "", norad_ids=(),
                             tle_warn_days: float = 3.0, space_weather_warn_days: float = 7.0,
                             space_weather_file: str = "", cb_source: str = "tle", discos: str = "",
                             refresh=(), solar_forecast: str = "default",
                             cb_method: str = DEFAULT_FORECAST_CB_METHOD, driver_fluctuations: str = "none") -> dict:
    """:func:`forecast` from the flow's typed parameters ("" / [] / "all" = the defaults)."""
    return forecast(executor, histories or None, watch_list or None, at or None, cases, dispersion,
                    None if lookback_days == "all" else float(lookback_days), out or None, artefacts or None,
                    list(norad_ids) or None, tle_warn_days, space_weather_warn_days, space_weather_file or None,
                    cb_source, discos or None, list(refresh) or None, cb_method=cb_method,
                    solar_forecast=solar_forecast, driver_fluctuations=driver_fluctuations)


@flow(name="leonid-forecast", task_runner=default_task_runner())
def forecast_flow(histories: str = "", watch_list: str = "", at: str = "", cases: int = DEFAULT_FORECAST_CASES,
                  dispersion: float | Literal["auto"] = DEFAULT_FORECAST_DISPERSION,
                  lookback_days: float | Literal["all"] = "all",
                  out: str = "", artefacts: str = "", norad_ids: list[int] = [],  # noqa: B006
                  tle_warn_days: float = 3.0, space_weather_warn_days: float = 7.0, space_weather_file: str = "",
                  cb_source: Literal["tle", "discos"] = "tle", discos: str = "",
                  refresh: list[RefreshStage] = [],  # noqa: B006
                  solar_forecast: SolarForecast = "default",
                  cb_method: Literal["solar-corrected", "response-corrected", "seed"] = DEFAULT_FORECAST_CB_METHOD,
                  driver_fluctuations: Literal["none", "bootstrap"] = "none") -> dict:
    """Deorbit-date distributions of objects flying at a date: latest element sets -> C_B ->
    observed space weather, then the MSFC forecast published by the date -> Monte Carlo.

    Args:
        histories: Histories directory (index.csv + histories/). Empty: the watch-list / NORAD ids'
            latest element sets, merged into the cached watch-list histories directory.
        watch_list: CSV with a norad_id column (e.g. catalogs/watch_list.csv): the objects to forecast.
        at: Forecast date, UTC ISO 8601 (2024-01-01 or 2024-01-01T12:00:00). Empty: now.
        cases: Dispersed Monte Carlo cases per object.
        dispersion: Drag dispersion d as a FRACTION (0.25 = 25 %), or auto: the predictive scenario's
            auto d for the C_B method (leonid_core.backtest.scenarios.AUTO_DISPERSION).
        lookback_days: C_B window ending at the latest element set [days, > 0], or "all" (every element set).
        out: Output directory for forecast.json, forecast.md and the deorbit-date figure. Empty: no files.
        artefacts: Artefact store (directory or fsspec URL). Empty: $LEONID_ARTEFACTS, else the
            per-user cache folder.
        norad_ids: Only these NORAD ids (added to the watch-list's).
        tle_warn_days: Warn when the latest element set is older than this at the date [days].
        space_weather_warn_days: Warn when observed space weather ends more than this before the date [days].
        space_weather_file: Observed space-weather file. Empty: the newest cached or packaged file.
        cb_source: tle (C_B estimated from the element sets) or discos (2.2 xSectAvg / mass from the
            DISCOS table of discos; objects without mass/area are listed as not forecast).
        discos: DISCOS object table (Parquet/CSV: satno, mass [kg], xSectAvg [m^2]) for cb_source discos.
        refresh: Stages to recompute even where cached artefacts exist (Prefect refresh_cache); this
            flow's stages: ingest, forecast (any other stage name is logged and recomputes nothing).
        solar_forecast: The solar-cycle forecast beyond the observations: msfc (NASA MSFC as
            published), anchored (MSFC anchored to the observed level), analog (anchored averaged
            with a phase-analog regression on the observed record), default (= analog).
        cb_method: seed (NRLMSISE-00 alone; the forecast's default: its p05..p95 band is calibrated,
            see DEFAULT_FORECAST_CB_METHOD), solar-corrected (NRLMSISE-00 times the solar-activity
            density correction, a power law in F81: the backtest's default) or response-corrected (the
            response-fraction form of that correction).
        driver_fluctuations: none (every case sees the forecast's smooth F10.7/Ap level) or bootstrap
            (each dispersed case's drivers carry day-to-day and storm fluctuations block-bootstrapped
            from the observed record before the date).
    """
    return forecast_from_parameters(PrefectExecutor(), histories, watch_list, at, cases, dispersion, lookback_days,
                                    out, artefacts, norad_ids, tle_warn_days, space_weather_warn_days,
                                    space_weather_file, cb_source, discos, refresh, solar_forecast,
                                    cb_method, driver_fluctuations)
