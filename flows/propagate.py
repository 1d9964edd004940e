"""Stage flow: Monte Carlo propagation of every object for one scenario and dispersion."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.parameters import SolarForecast, described
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest import scenarios as S
from leonid_core.backtest.scenarios import RefreshStage, Scenario
from leonid_core.store.steps import RunCounter
from tasks import backtest_tasks as bt


def propagated(executor, store, counter, histories: str, scenario: str, dispersion: float, cases: int,
               lookback_days: float, lead_days: float, norad_ids, space_weather_file: str,
               solar_forecast: str = "default") -> dict[int, str]:
    """ingest -> cb -> propagate (upstream stages reused); the propagate keys per object."""
    sw = bt.space_weather_params(space_weather_file or None)
    ingested = stages.ingest_stage(executor, store, counter, histories or None, list(norad_ids) or None)
    cb_keys = stages.cb_stage(executor, store, counter, ingested, lead_days, sw)
    return stages.propagate_stage(executor, store, counter, cb_keys, scenario, dispersion, cases, lookback_days,
                                  sw, solar_forecast=solar_forecast)


def propagate(executor, histories: str = "", scenario: str = "historical",
              dispersion: float = S.auto_dispersion("historical"), cases: int = S.DEFAULT_CASES,
              lookback_days: float = S.DEFAULT_LOOKBACK_DAYS, lead_days: float = S.DEFAULT_LEAD_DAYS,
              artefacts: str = "", norad_ids=(), space_weather_file: str = "", refresh=(),
              solar_forecast: str = "default") -> dict:
    """See :func:`propagate_flow`."""
    store = stages.open_store(artefacts or None, refresh, runs=("ingest", "cb", "propagate"),
                              what="the propagate stage flow")
    counter = RunCounter(["ingest", "cb", "propagate"])
    keys = propagated(executor, store, counter, histories, scenario, dispersion, cases, lookback_days, lead_days,
                      norad_ids, space_weather_file, solar_forecast)
    return {**counter.summary(), "keys": {str(k): v for k, v in keys.items()}}


@flow(name="leonid-propagate", task_runner=default_task_runner())
@described()
def propagate_flow(histories: str = "", scenario: Scenario = "historical",
                   dispersion: float = S.auto_dispersion("historical"), cases: int = S.DEFAULT_CASES,
                   lookback_days: float = S.DEFAULT_LOOKBACK_DAYS, lead_days: float = S.DEFAULT_LEAD_DAYS,
                   artefacts: str = "", norad_ids: list[int] = [], space_weather_file: str = "",  # noqa: B006
                   refresh: list[RefreshStage] = [], solar_forecast: SolarForecast = "default") -> dict:  # noqa: B006
    """Monte Carlo propagation of every object for one scenario and dispersion (cached)."""
    return propagate(PrefectExecutor(), histories, scenario, dispersion, cases, lookback_days, lead_days,
                     artefacts, norad_ids, space_weather_file, refresh, solar_forecast)
