"""Stage flow: Monte Carlo propagation of every object for one scenario and dispersion."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.store.steps import RunCounter


def propagate(executor, histories: str | None = None, scenario: str = "historical", dispersion: float = 0.25, cases: int = 20,
              lookback_days: float = 30.0, lead_days: float = 365.0, artefacts: str | None = None,
              norad_ids: list[int] | None = None,
              refresh: list[str] | None = None, solar_forecast: str = "default") -> dict:
    store = stages.open_store(artefacts, refresh)
    counter = RunCounter(["ingest", "cb", "propagate"])
    ingested = stages.ingest_stage(executor, store, counter, histories, norad_ids)
    cb_keys = stages.cb_stage(executor, store, counter, ingested, lead_days)
    keys = stages.propagate_stage(executor, store, counter, cb_keys, scenario, dispersion, cases, lookback_days,
                                  solar_forecast=solar_forecast)
    return {**counter.summary(), "keys": {str(k): v for k, v in keys.items()}}


@flow(name="leonid-propagate", task_runner=default_task_runner())
def propagate_flow(histories: str | None = None, scenario: str = "historical", dispersion: float = 0.25, cases: int = 20,
                   lookback_days: float = 30.0, lead_days: float = 365.0, artefacts: str | None = None,
                   norad_ids: list[int] | None = None,
                   refresh: list[str] | None = None, solar_forecast: str = "default") -> dict:
    return propagate(PrefectExecutor(), histories, scenario, dispersion, cases, lookback_days, lead_days,
                     artefacts, norad_ids, refresh, solar_forecast)
