"""Stage flow: scoring one scenario and dispersion (upstream stages reused from the store)."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.parameters import SolarForecast, described
from flows.propagate import propagated
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest import scenarios as S
from leonid_core.backtest.scenarios import RefreshStage, Scenario
from leonid_core.store.steps import RunCounter


def score(executor, histories: str = "", scenario: str = "historical",
          dispersion: float = S.auto_dispersion("historical"), cases: int = S.DEFAULT_CASES,
          lookback_days: float = S.DEFAULT_LOOKBACK_DAYS, lead_days: float = S.DEFAULT_LEAD_DAYS,
          n_boot: int = S.DEFAULT_N_BOOT, artefacts: str = "", norad_ids=(), space_weather_file: str = "",
          refresh=(), solar_forecast: str = "default") -> dict:
    """See :func:`score_flow`."""
    store = stages.open_store(artefacts or None, refresh, runs=S.STAGES, what="the score stage flow")
    counter = RunCounter(list(S.STAGES))
    pk = propagated(executor, store, counter, histories, scenario, dispersion, cases, lookback_days, lead_days,
                    norad_ids, space_weather_file, solar_forecast)
    key = stages.score_stage(executor, store, counter, pk, scenario, dispersion, n_boot)
    out = {**counter.summary(), "key": key}
    if key:
        out["summary"] = store.read_json("score", key, "summary")
    return out


@flow(name="leonid-score", task_runner=default_task_runner())
@described()
def score_flow(histories: str = "", scenario: Scenario = "historical",
               dispersion: float = S.auto_dispersion("historical"), cases: int = S.DEFAULT_CASES,
               lookback_days: float = S.DEFAULT_LOOKBACK_DAYS, lead_days: float = S.DEFAULT_LEAD_DAYS,
               n_boot: int = S.DEFAULT_N_BOOT, artefacts: str = "", norad_ids: list[int] = [],  # noqa: B006
               space_weather_file: str = "", refresh: list[RefreshStage] = [],  # noqa: B006
               solar_forecast: SolarForecast = "default") -> dict:
    """Scores (CRPS, median error, rank percentile, CvM) of one scenario and dispersion (cached)."""
    return score(PrefectExecutor(), histories, scenario, dispersion, cases, lookback_days, lead_days, n_boot,
                 artefacts, norad_ids, space_weather_file, refresh, solar_forecast)
