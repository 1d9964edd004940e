"""Cached step of the operational forecast (one artefact per object and date)."""

from __future__ import annotations

import pandas as pd

from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.operations.lifetime_forecast import ForecastNotPossible
from leonid_core.spaceweather.source import SpaceWeatherCoverageError
from tasks.artefact_tasks import stage_task
from leonid_core.store.code_versions import code_version
from tasks.backtest_tasks import _history, msfc_archive

FORECAST_VERSION = code_version("leonid_core.operations.lifetime_forecast")  # and every leonid_core module it imports


@stage_task("forecast", code_version=FORECAST_VERSION, exclude_on=(ForecastNotPossible, SpaceWeatherCoverageError))
def forecast_object_step(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """Deorbit-date distribution of one object at ``params['at_mjd']`` (upstream: ingest);
    ``cb_source``/``catalog_cb_m2_per_kg`` in params (absent = tle): a catalog C_B instead."""
    from leonid_core.operations.lifetime_forecast import AgeThresholds, forecast_object

    table = store.read_table("ingest", upstream["ingest"], "tle")
    ages = AgeThresholds(tle_warn_days=float(params.get("tle_warn_days", 3.0)),
                         space_weather_warn_days=float(params.get("space_weather_warn_days", 7.0)))
    try:
        f = forecast_object(int(params["norad_id"]), table, float(params["at_mjd"]),
                            _history(params["space_weather_file"]), archive=msfc_archive(params),
                            n_dispersed=int(params["cases"]),
                            dispersion=float(params["dispersion"]), lookback_days=params["lookback_days"],
                            catalog_cb_m2_per_kg=params.get("catalog_cb_m2_per_kg"),
                            cb_source=params.get("cb_source", "tle"), ages=ages,
                            source_file=params.get("history_file"), cb_method=params["cb_method"],
                            solar_forecast=params["solar_forecast"],
                            driver_fluctuations=params.get("driver_fluctuations", "none"))
    except ValueError as exc:  # e.g. no MSFC issue / observations too old for the date
        if isinstance(exc, (ForecastNotPossible, SpaceWeatherCoverageError)):
            raise
        raise ForecastNotPossible(f"object {params['norad_id']}: {exc}") from None
    cases = pd.DataFrame({"norad_id": f.norad_id, "case": range(f.deorbit_mjd.size), "scale": f.scale,
                          "flux_k": f.flux_k, "deorbit_mjd": f.deorbit_mjd})
    return {"cases": cases, "summary": f.summary()}
