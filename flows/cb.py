"""Stage flow: C_B estimation set-up per object (ingest reused from the artefact store)."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.parameters import described
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest.scenarios import DEFAULT_LEAD_DAYS, RefreshStage
from leonid_core.store.steps import RunCounter
from tasks import backtest_tasks as bt


def cb(executor, histories: str = "", artefacts: str = "", lead_days: float = DEFAULT_LEAD_DAYS,
       norad_ids=(), space_weather_file: str = "", refresh=()) -> dict:
    """See :func:`cb_flow`."""
    store = stages.open_store(artefacts or None, refresh, runs=("ingest", "cb"), what="the cb stage flow")
    counter = RunCounter(["ingest", "cb"])
    ingested = stages.ingest_stage(executor, store, counter, histories or None, list(norad_ids) or None)
    keys = stages.cb_stage(executor, store, counter, ingested, lead_days,
                           bt.space_weather_params(space_weather_file or None))
    return {**counter.summary(), "keys": {str(k): v for k, v in keys.items()}}


@flow(name="leonid-cb", task_runner=default_task_runner())
@described()
def cb_flow(histories: str = "", artefacts: str = "", lead_days: float = DEFAULT_LEAD_DAYS,
            norad_ids: list[int] = [], space_weather_file: str = "",  # noqa: B006
            refresh: list[RefreshStage] = []) -> dict:  # noqa: B006
    """Backtest set-up per object: truth, start state and instantaneous C_B traces (cached)."""
    return cb(PrefectExecutor(), histories, artefacts, lead_days, norad_ids, space_weather_file, refresh)
