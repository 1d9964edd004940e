"""Stage flow: scoring one scenario and dispersion (upstream stages reused from the store)."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.store.steps import RunCounter


def score(executor, histories: str | None = None, scenario: str = "historical", dispersion: float = 0.25, cases: int = 20,
          lookback_days: float = 30.0, lead_days: float = 365.0, n_boot: int = 100, artefacts: str | None = None,
          norad_ids: list[int] | None = None,
          refresh: list[str] | None = None, solar_forecast: str = "default") -> dict:
    store = stages.open_store(artefacts, refresh)
    counter = RunCounter(["ingest", "cb", "propagate", "score"])
    ingested = stages.ingest_stage(executor, store, counter, histories, norad_ids)
    cb_keys = stages.cb_stage(executor, store, counter, ingested, lead_days)
    pk = stages.propagate_stage(executor, store, counter, cb_keys, scenario, dispersion, cases, lookback_days,
                                solar_forecast=solar_forecast)
    key = stages.score_stage(executor, store, counter, pk, scenario, dispersion, n_boot)
    out = {**counter.summary(), "key": key}
    if key:
        out["summary"] = store.read_json("score", key, "summary")
    return out


@flow(name="leonid-score", task_runner=default_task_runner())
def score_flow(histories: str | None = None, scenario: str = "historical", dispersion: float = 0.25, cases: int = 20,
               lookback_days: float = 30.0, lead_days: float = 365.0, n_boot: int = 100,
               artefacts: str | None = None, norad_ids: list[int] | None = None,
               refresh: list[str] | None = None, solar_forecast: str = "default") -> dict:
    return score(PrefectExecutor(), histories, scenario, dispersion, cases, lookback_days, lead_days, n_boot,
                 artefacts, norad_ids, refresh, solar_forecast)
